"""The `shockbench` command: dispatches to one module per subcommand.

Each subcommand module in `tools/` provides
`add_subparser(subparsers) -> argparse.ArgumentParser` and `run(args) -> int`.
"""

from __future__ import annotations

import argparse
import faulthandler
import importlib
import io
import os
import signal
import sys
from collections.abc import Callable
from types import ModuleType

# subcommand name -> module under tools/
SUBCOMMANDS: dict[str, str] = {
    "simulate": "tools.cmd_simulate",
    "figures": "tools.cmd_figures",
    "dbc": "tools.cmd_dbc",
    "bus": "tools.cmd_bus",
    "plant": "tools.cmd_plant",
    "ecu": "tools.cmd_ecu",
    "dash": "tools.cmd_dash",
    "record": "tools.cmd_record",
    "bench": "tools.cmd_bench",
    "calibrate": "tools.cmd_calibrate",
    "replay": "tools.cmd_replay",
    "import-csv": "tools.cmd_import_csv",
    "import-log": "tools.cmd_import_log",
    "eval": "tools.cmd_eval",
    "diag": "tools.cmd_diag",
}


class CliError(Exception):
    """A bad argument or input: printed as one line, exit code 2."""


def int_in_range(what: str, lo: int, hi: int, example: str) -> Callable[[str], int]:
    """An argparse type: decimal or 0x-hex text to an int in lo..hi, else a message naming
    `what`, e.g. int_in_range("an 11-bit CAN id", 0, 0x7FF, "0x7A2")."""

    def parse(text: str) -> int:
        try:
            value = int(text, 0)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {what} (e.g. {example})") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"{text} is not {what} ({lo:#x}..{hi:#x})")
        return value

    return parse


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="shockbench",
        description="CAN-bus ECU emulator that detects worn suspension dampers.",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    subparsers.required = True
    for module_name in SUBCOMMANDS.values():
        module: ModuleType = importlib.import_module(module_name)
        module.add_subparser(subparsers)
    return parser


def _stacks_on_sigusr1() -> None:
    """`kill -USR1 PID` prints every thread's stack to stderr: for diagnosing a hang."""
    if not hasattr(signal, "SIGUSR1"):
        return
    try:
        faulthandler.register(signal.SIGUSR1, all_threads=True)
    except (AttributeError, ValueError, io.UnsupportedOperation):  # stderr is not a file
        pass


def main(argv: list[str] | None = None) -> int:
    _stacks_on_sigusr1()
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        rc = int(args.run(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, not at interpreter exit
        return rc
    except BrokenPipeError:
        # the reader went away (`| head`): stop quietly like a Unix tool, and point stdout
        # at /dev/null so that the interpreter's final flush cannot raise again
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141  # 128 + SIGPIPE: what a shell reports for a tool the signal stopped
    except CliError as err:
        print(f"shockbench {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"shockbench {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    # `python -m tools.cli` runs this file as __main__; dispatch through the imported module
    # so that subcommands' `tools.cli.CliError` is the class caught above.
    sys.exit(importlib.import_module("tools.cli").main())
