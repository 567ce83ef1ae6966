"""`shockbench import-csv IN.csv -o OUT.log`: measured accelerometer CSV -> a candump log.

Reads the CSV format of `shockbench simulate --csv` (time_s, speed_kph, body_<c>, wheel_<c>
for any subset of corners; m/s^2 as the accelerometers read; any constant rate >= 100 Hz),
resamples to the 200 Hz bus rate through an anti-alias FIR, quantises to 1/2048 g counts
(values beyond +-16 g are clipped and counted) and writes the plant's E2E-protected frames.
The output suffix chooses the format (.log candump, .asc, .blf, ...).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from tools.cli import CliError


def add_subparser(subparsers: Any) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "import-csv", help="turn measured accelerometer CSV into a CAN log for replay",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("input", type=Path, metavar="IN.csv")
    parser.add_argument("-o", "--output", type=Path, required=True, metavar="OUT.log",
                        help="CAN log to write (suffix: .log, .asc, .blf, ...)")
    parser.add_argument("--channel", default="can0", help="channel name in the log (can0)")
    parser.set_defaults(run=run)
    return parser


def run(args: argparse.Namespace) -> int:
    from tools.csv_import import CsvError, read_measured_csv, to_bus_samples, write_candump

    if not args.input.is_file():
        raise CliError(f"{args.input}: no such file")
    if not args.output.parent.is_dir():
        raise CliError(f"{args.output}: directory {args.output.parent} does not exist")
    try:
        data = read_measured_csv(args.input)
    except CsvError as err:
        raise CliError(str(err)) from None
    samples = to_bus_samples(data)
    try:
        count = write_candump(samples, args.output, channel=args.channel)
    except ValueError as err:  # unknown output suffix
        raise CliError(f"{args.output}: {err}") from None
    except OSError as err:
        raise CliError(f"{args.output}: {err.strerror or err}") from None
    clipped = ", ".join(f"{k} {v}" for k, v in samples.clipped.items())
    print(f"shockbench import-csv: {len(data.time_s)} rows at {data.rate_hz:.6g} Hz "
          f"({', '.join(data.corners)}) -> {len(samples.time_s)} ticks at 200 Hz, {count} frames "
          f"written to {args.output}; clipped samples: {clipped or 'none'}")
    return 0
