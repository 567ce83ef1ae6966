"""Opening the CAN bus the way python-can users expect, with a loopback default.

Options are python-can's own (`can.cli.add_bus_arguments`: -i/--interface, -c/--channel,
-b/--bitrate, --bus-kwargs ...), then python-can's config file (~/.canrc, can.ini) and
environment variables (CAN_INTERFACE, CAN_CHANNEL, CAN_BITRATE, CAN_CONFIG).

When none of these names an interface, the bus is python-can-remote's `remote` interface at
``ws://127.0.0.1:54701/``: a python-can-remote server (see `shockbench bus`) sharing one
python-can `virtual` channel between processes, bound to 127.0.0.1 only.

On-demand start: a command that opens a remote bus on a loopback address where nothing listens
starts the server itself, in a daemon thread of its own process, for that process's lifetime
(no detached processes, so nothing can leak). Other processes then use it; when the hosting
process ends they get `BusError` ("CAN bus went away"). `shockbench bench` runs the server as
its own process instead.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import socket
import threading
import time
from collections.abc import Iterator
from typing import Any
from urllib.parse import urlparse

import can
import can.cli
import can_remote
from can_remote.client import RemoteBus
from can_remote.protocol import RemoteError
from can_remote.server import RemoteServer
from can_remote.websocket import WebsocketClosed

LOOPBACK_HOST = "127.0.0.1"
DEFAULT_PORT: int = can_remote.DEFAULT_PORT  # 54701, python-can-remote's own default
VIRTUAL_CHANNEL = "shockbench"
BUS_KEYS = ("interface", "channel", "bitrate", "fd", "data_bitrate", "timing", "bus_kwargs")
# A filter no frame matches (extended id 0 is unused): for processes that only transmit, so
# the server does not queue the whole bus for a client that never reads it.
TX_ONLY_FILTERS = [{"can_id": 0, "can_mask": 0x1FFFFFFF, "extended": True}]


class BusError(Exception):
    """The bus cannot be opened or went away (a one-line message)."""


def default_url(port: int = DEFAULT_PORT) -> str:
    return f"ws://{LOOPBACK_HOST}:{port}/"


def add_bus_arguments(parser: argparse.ArgumentParser) -> None:
    """python-can's bus options (-i, -c, -b, --fd, --bus-kwargs, ...)."""
    can.cli.add_bus_arguments(parser)


def given_config(namespace: argparse.Namespace) -> dict[str, Any]:
    """The bus options actually given on the command line."""
    config = {k: getattr(namespace, k) for k in BUS_KEYS if k in namespace}
    config.update(config.pop("bus_kwargs", None) or {})
    return config


def resolve_config(namespace: argparse.Namespace | None = None) -> dict[str, Any]:
    """Bus config from the command line, python-can's config file and environment variables;
    the loopback remote bus when none of them names an interface."""
    given = given_config(namespace) if namespace is not None else {}
    try:
        config = dict(can.util.load_config(config=given))
    except can.CanInterfaceNotImplementedError:
        config = {}
    except (ValueError, TypeError) as err:
        raise BusError(f"bad CAN bus configuration: {err}") from None
    if config.get("interface") is None:
        if given.get("channel") is not None:
            raise BusError(f"--channel {given['channel']} given without -i/--interface")
        config["interface"] = "remote"
        config["channel"] = default_url()
    elif config["interface"] == "remote" and config.get("channel") is None:
        config["channel"] = default_url()
    return config


def loopback_port(config: dict[str, Any]) -> int | None:
    """TCP port if `config` is a remote bus on this machine's loopback, else None."""
    if config.get("interface") != "remote" or not config.get("channel"):
        return None
    channel = str(config["channel"])
    url = urlparse(channel if "://" in channel else "ws://" + channel)
    if url.hostname not in ("127.0.0.1", "localhost"):
        return None
    return url.port or 80


def describe(config: dict[str, Any]) -> str:
    return f"{config.get('interface')} {config.get('channel')}"


def free_port(host: str = LOOPBACK_HOST) -> int:
    """A TCP port nothing listens on right now (for a private loopback bus in tests)."""
    with socket.socket() as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def is_listening(port: int, host: str = LOOPBACK_HOST, timeout_s: float = 0.5) -> bool:
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            return True
    except OSError:
        return False


def wait_listening(port: int, timeout_s: float = 10.0, host: str = LOOPBACK_HOST) -> None:
    """Block until something listens on `port`; BusError after `timeout_s`."""
    deadline = time.monotonic() + timeout_s
    while not is_listening(port, host):
        if time.monotonic() > deadline:
            raise BusError(f"no CAN bus server on {host}:{port} after {timeout_s:g} s")
        time.sleep(0.05)


def make_server(
    port: int = DEFAULT_PORT, serve_config: dict[str, Any] | None = None
) -> RemoteServer:
    """A python-can-remote server on 127.0.0.1:`port` (not yet serving).

    `serve_config` is the bus it shares (default: python-can's virtual channel "shockbench").
    The server's config overrides what clients ask for.
    """
    config = serve_config or {"interface": "virtual", "channel": VIRTUAL_CHANNEL}
    try:
        return RemoteServer(host=LOOPBACK_HOST, port=port, **config)
    except OSError as err:
        if err.errno == errno.EADDRINUSE:
            raise BusError(f"port {LOOPBACK_HOST}:{port} is already in use") from None
        raise BusError(f"cannot listen on {LOOPBACK_HOST}:{port}: {err.strerror}") from None


def start_server_thread(port: int = DEFAULT_PORT) -> RemoteServer:
    """Serve the virtual bus from a daemon thread of this process; returns the server
    (`stop_server` stops it early)."""
    server = make_server(port)
    thread = threading.Thread(
        target=server.serve_forever, kwargs={"poll_interval": 0.2}, daemon=True,
        name=f"shockbench-bus-{port}",
    )
    thread.start()
    return server


def stop_server(server: RemoteServer) -> None:
    """Stop serving and drop every client connection (clients then get BusError)."""
    server.shutdown()
    server.server_close()
    for client in list(server.clients):
        with contextlib.suppress(OSError):
            client._ws.socket.shutdown(socket.SHUT_RDWR)


_hosted: dict[int, RemoteServer] = {}


def ensure_server(config: dict[str, Any]) -> RemoteServer | None:
    """Start an in-process server if `config` is a loopback remote bus nobody serves."""
    port = loopback_port(config)
    if port is None or is_listening(port):
        return None
    if port in _hosted:
        return _hosted[port]
    try:
        server = start_server_thread(port)
    except BusError:
        if is_listening(port):  # another process won the race
            return None
        raise
    _hosted[port] = server
    return server


def open_bus(
    namespace: argparse.Namespace | None = None,
    *,
    autostart: bool = True,
    tx_only: bool = False,
    **kwargs: Any,
) -> can.BusABC:
    """Open the configured bus (see the module docstring); BusError if that fails.

    `tx_only`: the caller never receives (frames for it are filtered out at the source).
    Extra `kwargs` go to the bus constructor.
    """
    namespace = namespace if namespace is not None else argparse.Namespace()
    config = resolve_config(namespace)
    if autostart:
        ensure_server(config)
    if tx_only:
        kwargs.setdefault("can_filters", TX_ONLY_FILTERS)
    defaults = {k: v for k, v in config.items() if k in ("interface", "channel")}
    try:
        return can.cli.create_bus_from_namespace(namespace, **{**defaults, **kwargs})
    except argparse.ArgumentError as err:
        cause = err.__cause__ or err
        if isinstance(cause, ConnectionRefusedError):
            reason = "nothing listens there (start `shockbench bus`)"
        else:
            reason = str(cause) or type(cause).__name__
        raise BusError(f"cannot open CAN bus {describe(config)}: {reason}") from None


def shutdown_quietly(bus: can.BusABC | None, close_timeout_s: float = 2.0) -> None:
    """Shut a bus down, ignoring a server that has already gone.

    A remote bus gets at most `close_timeout_s` for the server's close reply:
    python-can-remote's own `RemoteBus.shutdown` waits for it without a deadline.
    """
    if bus is None:
        return
    try:
        if isinstance(bus, RemoteBus):
            _close_remote(bus, close_timeout_s)
        else:
            bus.shutdown()
    except Exception:  # the peer is gone: mark it shut down so __del__ does not retry
        with contextlib.suppress(Exception):
            can.BusABC.shutdown(bus)


def _close_remote(bus: RemoteBus, timeout_s: float) -> None:
    """The websocket close handshake with a deadline, then the socket closed regardless."""
    if bus._is_shutdown:
        return
    try:
        bus.remote_protocol.close()
        deadline_s = time.monotonic() + timeout_s
        while (left_s := deadline_s - time.monotonic()) > 0:
            try:
                bus.remote_protocol.recv(min(left_s, 0.2))
            except WebsocketClosed:
                break
            except RemoteError:
                pass
    finally:
        with contextlib.suppress(OSError):
            bus.socket.close()
        can.BusABC.shutdown(bus)


@contextlib.contextmanager
def bus_errors(bus: can.BusABC | None = None) -> Iterator[None]:
    """Turn a vanished bus (closed socket, CanError) into BusError."""
    try:
        yield
    except (WebsocketClosed, ConnectionError, can.CanError) as err:
        where = f" ({bus.channel_info})" if bus is not None else ""
        raise BusError(f"CAN bus went away{where}: {err or type(err).__name__}") from None
    except OSError as err:
        where = f" ({bus.channel_info})" if bus is not None else ""
        raise BusError(f"CAN bus went away{where}: {err.strerror or err}") from None
