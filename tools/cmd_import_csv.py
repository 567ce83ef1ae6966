"""`shockbench import-csv IN.csv -o OUT.log`: measured accelerometer CSV -> a candump log.

Reads the CSV format of `shockbench simulate --csv` (time_s, speed_kph, body_<c>, wheel_<c>
for any subset of corners; m/s^2 as the accelerometers read; any constant rate >= 100 Hz),
resamples to the 200 Hz bus rate through an anti-alias FIR, quantises to 1/2048 g counts
(values beyond +-16 g are clipped and counted) and writes the plant's E2E-protected frames.
The output suffix chooses the format (.log candump, .asc, .blf, ...).

A measurement file with its own layout: name its columns (the others are ignored),
delimiter, decimal comma and units, e.g.

  shockbench import-csv run.csv -o run.log --delimiter ';' --decimal-comma \\
      --column time_s='Zeit [ms]' --time-unit ms --column speed_kph=v_Fzg --speed-unit mps \\
      --column body_fl=-AccZ_Body_FL --column wheel_fl=-AccZ_Wheel_FL --accel-unit g

(a leading '-' negates a column: an axis that points down reads -1 g at rest).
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
    parser.add_argument("--column", action="append", default=[], metavar="NAME=HEADER",
                        help="read NAME (time_s, speed_kph, body_<c>, wheel_<c>, ride_<c>) "
                             "from the file's column HEADER ('-HEADER': negated); repeatable. "
                             "With any --column the file's other columns are ignored")
    parser.add_argument("--delimiter", default=",",
                        help="field separator (default ','; 'tab' for a tab)")
    parser.add_argument("--decimal-comma", action="store_true",
                        help="numbers written 9,81 (needs another delimiter)")
    parser.add_argument("--accel-unit", choices=("mps2", "g"), default="mps2",
                        help="unit of the body_ and wheel_ columns (default m/s^2)")
    parser.add_argument("--speed-unit", choices=("kph", "mps", "mph"), default="kph",
                        help="unit of the speed column (default km/h)")
    parser.add_argument("--time-unit", choices=("s", "ms"), default="s",
                        help="unit of the time column (default s)")
    parser.add_argument("--add-gravity", action="store_true",
                        help="the accelerations have gravity removed (0 at rest): add +1 g, "
                             "as the ECU expects specific force")
    parser.set_defaults(run=run)
    return parser


def _layout(args: argparse.Namespace) -> Any:
    from tools.csv_import import CsvLayout

    columns: dict[str, str] = {}
    for item in args.column:
        name, sep, header = item.partition("=")
        if not sep or not name.strip() or not header.strip():
            raise CliError(f"--column {item!r}: expected NAME=HEADER")
        if name.strip() in columns:
            raise CliError(f"--column {name.strip()}: given twice")
        columns[name.strip()] = header.strip()
    delimiter = "\t" if args.delimiter in ("tab", "\\t") else args.delimiter
    return CsvLayout(columns, delimiter, args.decimal_comma, args.accel_unit, args.speed_unit,
                     args.time_unit, args.add_gravity)


def run(args: argparse.Namespace) -> int:
    from tools.csv_import import (
        CsvError,
        fewer_corners_hint,
        read_measured_csv,
        to_bus_samples,
        write_candump,
    )

    try:
        layout = _layout(args)
    except CsvError as err:
        raise CliError(str(err)) from None
    if not args.input.is_file():
        raise CliError(f"{args.input}: no such file")
    if not args.output.parent.is_dir():
        raise CliError(f"{args.output}: directory {args.output.parent} does not exist")
    try:
        data = read_measured_csv(args.input, layout)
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
          f"written to {args.output}; clipped samples: {clipped or 'none'}"
          + (f"; ignored columns: {', '.join(data.ignored_columns)}"
             if data.ignored_columns else "")
          + fewer_corners_hint(data.corners))
    return 0
