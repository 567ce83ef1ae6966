"""`shockbench import-log IN.blf --dbc CAR.dbc --signal ... -o OUT.log`: another car's CAN
log -> a log of Shockbench's frames, for `shockbench replay`.

Decodes the mapped signals with cantools under the car's own DBC, puts the accelerometer
frames on one uniform grid (frames lost or undecodable stay lost: that corner's ACCEL
frames around them are left out, never filled in), resamples to the 200 Hz bus rate like
import-csv and writes the plant's E2E-protected frames. For example, body accelerometers in
g on 0x3A0, wheel ones on 0x3A1 and 0x3A2, an axis pointing down at the front left, speed
in km/h:

  shockbench import-log drive.blf --dbc car.dbc -o drive.log \\
      --signal speed_kph=ESP_21.VEH_SPEED \\
      --signal body_fl=-BODY_ACC.AZ_FL --signal wheel_fl=WHEEL_ACC_F.AZ_FL ...

Units come from the DBC (g, m/s^2, km/h, m/s, mph, mm) unless --accel-unit, --speed-unit or
--ride-unit name them. `--list` shows which of the DBC's messages the log holds, at what
rate, with their signals' units, to choose the mapping from.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from tools.cli import CliError


def add_subparser(subparsers: Any) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "import-log", help="turn another car's CAN log (its own DBC) into a log for replay",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("input", type=Path, metavar="IN.log",
                        help="CAN log (.log .asc .blf .trc ..., as replay reads)")
    parser.add_argument("--dbc", type=Path, required=True, metavar="CAR.dbc",
                        help="the log's CAN matrix (DBC, or any format cantools reads)")
    parser.add_argument("--signal", action="append", default=[], metavar="NAME=[-]MSG.SIG",
                        help="read NAME (speed_kph, body_<c>, wheel_<c>, ride_<c>) from "
                             "signal SIG of message MSG ('-': negated); repeatable")
    parser.add_argument("-o", "--output", type=Path, metavar="OUT.log",
                        help="log to write (suffix: .log, .asc, .blf, ...); required unless "
                             "--list")
    parser.add_argument("--list", action="store_true",
                        help="list the log's ids with their DBC messages, rates and signals "
                             "(units, scales), to choose the --signal mapping; writes nothing")
    parser.add_argument("--counter", action="append", default=[], metavar="MSG.SIG",
                        help="an accelerometer message's alive counter: its frames take their "
                             "sample slots from it, not from their timestamps (logs whose "
                             "timestamps jitter by more than half a period); repeatable")
    parser.add_argument("--source-channel", metavar="CH",
                        help="use frames of this channel only (a log of several buses)")
    parser.add_argument("--channel", default="can0", help="channel name in the output (can0)")
    parser.add_argument("--accel-unit", choices=("g", "mps2"),
                        help="unit of the accelerometer signals (default: the DBC's)")
    parser.add_argument("--speed-unit", choices=("kph", "mps", "mph"),
                        help="unit of the speed signal (default: the DBC's)")
    parser.add_argument("--ride-unit", choices=("mm", "cm", "m"),
                        help="unit of the ride-height signals (default: the DBC's)")
    parser.add_argument("--add-gravity", action="store_true",
                        help="the accelerations have gravity removed (0 at rest): add +1 g")
    parser.set_defaults(run=run)
    return parser


def run(args: argparse.Namespace) -> int:
    from tools.csv_import import fewer_corners_hint, write_candump
    from tools.log_import import (
        LogImportError,
        import_log,
        load_dbc,
        parse_counters,
        parse_signal_map,
    )
    from tools.log_survey import survey_log, survey_text

    if not args.input.is_file():
        raise CliError(f"{args.input}: no such file")
    if args.list:
        try:
            db = load_dbc(args.dbc)
            surveys, read_stats = survey_log(args.input, db)
        except LogImportError as err:
            raise CliError(str(err)) from None
        print(survey_text(surveys, read_stats, db))
        return 0
    if args.output is None:
        raise CliError("-o/--output OUT.log is required (or --list)")
    if not args.output.parent.is_dir():
        raise CliError(f"{args.output}: directory {args.output.parent} does not exist")
    try:
        sources = parse_signal_map(args.signal)
        db = load_dbc(args.dbc)
        units = {"body": args.accel_unit, "wheel": args.accel_unit, "speed": args.speed_unit,
                 "ride": args.ride_unit}
        result = import_log(args.input, db, sources, units, args.source_channel,
                            args.add_gravity, counters=parse_counters(args.counter, db, sources))
    except LogImportError as err:
        raise CliError(str(err)) from None
    try:
        count = write_candump(result.samples, args.output, channel=args.channel,
                              present=result.present)
    except ValueError as err:  # unknown output suffix
        raise CliError(f"{args.output}: {err}") from None
    except OSError as err:
        raise CliError(f"{args.output}: {err.strerror or err}") from None
    s, stats = result.samples, result.stats
    incomplete = ", ".join(f"{c} {k}" for c, k in result.incomplete_slots.items() if k)
    left_out = ", ".join(f"{c} {k}" for c, k in result.left_out.items() if k)
    undecodable = ", ".join(f"{k} {v} (first: {stats.first_undecodable[k]})"
                            for k, v in stats.undecodable.items())
    clipped = ", ".join(f"{k} {v}" for k, v in s.clipped.items())
    print(f"shockbench import-log: {sum(stats.frames.values())} frames of "
          f"{len(stats.frames)} messages decoded; accelerometers at {result.input_rate_hz:.6g} "
          f"Hz ({', '.join(s.corners)}), {result.input_slots} samples, with a frame missing: "
          f"{incomplete or 'none'} -> {len(s.time_s)} ticks at 200 Hz, ACCEL frames left out "
          f"around the missing ones: {left_out or 'none'}; {count} frames written to "
          f"{args.output}; clipped samples: {clipped or 'none'}; undecodable frames: "
          f"{undecodable or 'none'}; speed held over {result.speed_held_ticks} ticks; "
          f"other frames: {stats.other_frames} ids not mapped, {stats.other_channel} on other "
          f"channels; malformed lines: {stats.read.malformed_lines}"
          + (f" (first {stats.read.first_bad})" if stats.read.first_bad else "")
          + fewer_corners_hint(s.corners))
    return 0
