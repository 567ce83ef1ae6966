"""`shockbench dash`: the dashboard listener (rich display, or one line per event with --plain)."""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from pathlib import Path
from typing import Any, TextIO

import can
from rich.console import Console
from rich.live import Live

from dbc import bus as dbc_bus
from dbc import load_database
from tools.cli import CliError
from tools.dashboard.listener import DashboardListener
from tools.dashboard.model import DashboardModel, Event
from tools.dashboard.plain import format_event, format_summary
from tools.dashboard.render import render
from tools.signals import stop_on_signals

REFRESH_HZ = 4.0


def add_subparser(subparsers: Any) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "dash",
        help="dashboard listener: lamp, damper health, DTCs, bus statistics",
        description="Listen to the ECU's frames and show the SERVICE DAMPER lamp, per-corner "
        "health and state, DTCs and bus statistics. Exits on SIGINT/SIGTERM, after "
        "--duration-s, or (code 1) when the bus goes away.",
    )
    dbc_bus.add_bus_arguments(parser)
    parser.add_argument("--plain", action="store_true", help="one line per event, no display")
    parser.add_argument(
        "--duration-s", type=float, default=None, metavar="T", help="stop after T seconds"
    )
    parser.add_argument(
        "--summary-json", type=Path, default=None, metavar="FILE", help="write the summary here"
    )
    parser.add_argument(
        "--time-scale", type=float, default=1.0, metavar="X",
        help="bus seconds per wall second, e.g. the plant's --speedup: frames/s and bus load "
        "are then per second of bus time (default 1)",
    )
    parser.set_defaults(run=run)
    return parser


def dbc_bitrate_bps() -> int:
    db = load_database()
    baud = db.dbc.attributes.get("Baudrate") if db.dbc else None
    return int(baud.value) if baud is not None else 500_000


def run(args: argparse.Namespace, out: TextIO | None = None) -> int:
    out = out if out is not None else sys.stdout
    if args.duration_s is not None and not args.duration_s > 0:
        raise CliError(f"--duration-s must be positive, got {args.duration_s:g}")
    if args.summary_json is not None and not args.summary_json.parent.is_dir():
        raise CliError(f"--summary-json: directory {args.summary_json.parent} does not exist")
    bitrate_bps = getattr(args, "bitrate", None) or dbc_bitrate_bps()
    if bitrate_bps <= 0:
        raise CliError(f"--bitrate must be positive, got {bitrate_bps}")
    if not args.time_scale > 0:
        raise CliError(f"--time-scale must be positive, got {args.time_scale:g}")
    try:
        bus = dbc_bus.open_bus(args)
    except dbc_bus.BusError as err:
        raise CliError(str(err)) from None

    model = DashboardModel(bitrate_bps=bitrate_bps, time_scale=args.time_scale)
    print_lock = threading.Lock()

    def print_events(events: list[Event]) -> None:
        t0_s = model.first_t_s if model.first_t_s is not None else events[0].t_s
        with print_lock:
            for event in events:
                print(format_event(event, t0_s), file=out, flush=True)

    listener = DashboardListener(model, on_events=print_events if args.plain else None)
    notifier = can.Notifier(bus, [listener], timeout=0.1)
    deadline = time.monotonic() + args.duration_s if args.duration_s is not None else None
    try:
        with stop_on_signals() as stop:  # SIGINT / SIGTERM end the run normally
            if args.plain:
                while not _should_stop(stop, listener, deadline):
                    stop.wait(0.05)
            else:
                console = Console(file=out)
                with Live(console=console, refresh_per_second=REFRESH_HZ) as live:
                    while True:
                        with listener.lock:
                            live.update(render(model, time.time()))
                        if _should_stop(stop, listener, deadline):
                            break
                        stop.wait(1.0 / REFRESH_HZ)
    finally:
        notifier.stop()
        dbc_bus.shutdown_quietly(bus)  # a vanished remote bus cannot close cleanly

    with listener.lock:
        summary = model.summary()
    with print_lock:
        for line in format_summary(summary):
            print(line, file=out, flush=True)
    if args.summary_json is not None:
        args.summary_json.write_text(json.dumps(summary, indent=2) + "\n")
    if model.bus_lost is not None:
        print(f"shockbench dash: error: CAN bus went away: {model.bus_lost}", file=sys.stderr)
        return 1
    return 0


def _should_stop(
    stop: threading.Event, listener: DashboardListener, deadline: float | None
) -> bool:
    if stop.is_set() or listener.lost.is_set():
        return True
    return deadline is not None and time.monotonic() >= deadline

