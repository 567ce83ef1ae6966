"""`shockbench record -o FILE`: write what is on the bus through python-can's writers.

The file format follows the suffix (.log candump, .asc, .blf, .csv, ...; can.Logger). Text
formats are flushed at least every 0.2 s; SIGTERM or SIGINT stop the recording cleanly,
draining frames already received and closing the file, so nothing received is lost.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import can

from dbc import bus as canbus
from tools.cli import CliError
from tools.signals import stop_on_signals

FLUSH_EVERY_S = 0.2
DRAIN_S = 0.3


def add_subparser(subparsers: Any) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "record", help="record the bus to a candump .log / .asc / .blf file",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("-o", "--output", required=True, type=Path, metavar="FILE",
                        help="output file; the suffix chooses the format (.log, .asc, .blf)")
    parser.add_argument("--duration", type=float, default=None, metavar="S",
                        help="stop after S seconds (default: until SIGTERM / Ctrl-C)")
    parser.add_argument("--count", type=int, default=None, metavar="N",
                        help="stop after N frames")
    canbus.add_bus_arguments(parser)
    parser.set_defaults(run=run)
    return parser


def _open_logger(path: Path) -> Any:
    if not path.parent.is_dir():
        raise CliError(f"{path}: directory {path.parent} does not exist")
    try:
        return can.Logger(path)
    except ValueError as err:  # unknown suffix
        raise CliError(f"{path}: {err}") from None


def _flush(logger: Any) -> None:
    file = getattr(logger, "file", None)
    if file is not None and hasattr(file, "flush") and not getattr(file, "closed", False):
        file.flush()


def run(args: argparse.Namespace) -> int:
    if args.duration is not None and args.duration <= 0:
        raise CliError(f"--duration {args.duration:g} must be > 0")
    if args.count is not None and args.count <= 0:
        raise CliError(f"--count {args.count} must be > 0")
    try:
        bus = canbus.open_bus(args)
    except canbus.BusError as err:
        raise CliError(str(err)) from None
    try:
        logger = _open_logger(args.output)
    except CliError:
        canbus.shutdown_quietly(bus)
        raise
    count = 0
    error: str | None = None
    print(f"shockbench record: recording {bus.channel_info} to {args.output}", flush=True)
    try:
        with stop_on_signals() as stop, canbus.bus_errors(bus):
            start = last_flush = time.monotonic()
            while not stop.is_set():
                msg = bus.recv(0.1)
                now = time.monotonic()
                if msg is not None:
                    logger.on_message_received(msg)
                    count += 1
                    if args.count is not None and count >= args.count:
                        break
                if now - last_flush >= FLUSH_EVERY_S:
                    _flush(logger)
                    last_flush = now
                if args.duration is not None and now - start >= args.duration:
                    break
            if stop.is_set():  # drain what already arrived
                drain_end = time.monotonic() + DRAIN_S
                while time.monotonic() < drain_end:
                    msg = bus.recv(0.05)
                    if msg is None:
                        break
                    logger.on_message_received(msg)
                    count += 1
    except canbus.BusError as err:
        error = str(err)
    finally:
        logger.stop()
        canbus.shutdown_quietly(bus)
    print(f"shockbench record: {count} frames written to {args.output}", flush=True)
    if error:
        print(f"shockbench record: error: {error}", file=sys.stderr)
        return 1
    return 0
