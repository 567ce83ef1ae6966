"""`shockbench bus`: share one CAN bus between processes over loopback (python-can-remote).

Serves python-can's `virtual` channel "shockbench" (or, with --serve-interface and
--serve-channel, any python-can bus, e.g. a SocketCAN vcan0) on ws://127.0.0.1:PORT/,
listening on 127.0.0.1 only. Every other command's default bus is this server (see dbc/bus.py).
"""

from __future__ import annotations

import argparse
import threading
from typing import Any

import can.cli

from dbc import bus as canbus
from tools.cli import CliError
from tools.signals import stop_on_signals


def add_subparser(subparsers: Any) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "bus",
        help="serve the shared loopback CAN bus (python-can-remote on a virtual bus)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "-p", "--port", type=int, default=None,
        help="TCP port on 127.0.0.1 (default: the port of the configured remote bus, "
        f"else {canbus.DEFAULT_PORT})",
    )
    can.cli.add_bus_arguments(parser, prefix="serve", group_title="bus to serve (default virtual)")
    parser.set_defaults(run=run)
    return parser


def default_port() -> int:
    try:
        config = canbus.resolve_config()
    except canbus.BusError:
        return canbus.DEFAULT_PORT
    return canbus.loopback_port(config) or canbus.DEFAULT_PORT


def serve_config(args: argparse.Namespace) -> dict[str, Any] | None:
    config: dict[str, Any] = {}
    for key in ("interface", "channel", "bitrate", "fd", "data_bitrate", "timing", "bus_kwargs"):
        dest = f"serve_{key}"
        if dest in args:
            if key == "bus_kwargs":
                config.update(getattr(args, dest))
            else:
                config[key] = getattr(args, dest)
    if not config:
        return None
    if "interface" not in config:
        raise CliError("--serve-channel/--serve-bitrate given without --serve-interface")
    if config["interface"] == "remote":
        raise CliError("--serve-interface remote would serve a bus that is itself remote")
    if config["interface"] == "virtual":
        config.setdefault("channel", canbus.VIRTUAL_CHANNEL)
    # check the served bus opens before accepting clients
    try:
        can.Bus(**config).shutdown()
    except Exception as err:  # python-can backends raise many kinds
        where = f"{config['interface']} {config.get('channel')}"
        raise CliError(f"cannot open {where}: {err}") from None
    return config


def run(args: argparse.Namespace) -> int:
    port = args.port if args.port is not None else default_port()
    if not 0 < port < 65536:
        raise CliError(f"--port {port} out of range 1..65535")
    config = serve_config(args)
    try:
        server = canbus.make_server(port, config)
    except canbus.BusError as err:
        raise CliError(str(err)) from None
    served = config or {"interface": "virtual", "channel": canbus.VIRTUAL_CHANNEL}
    print(
        f"shockbench bus: serving {served['interface']} {served.get('channel')} "
        f"on {canbus.default_url(port)} (127.0.0.1 only); Ctrl-C stops",
        flush=True,
    )
    thread = threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.2})
    with stop_on_signals() as stop:
        thread.start()
        while not stop.wait(0.5):
            pass
    server.shutdown()
    server.server_close()
    thread.join(5)
    print("shockbench bus: stopped", flush=True)
    return 0
