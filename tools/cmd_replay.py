"""`shockbench replay FILE`: run the ECU over a CAN log as fast as it can, or play the log on
the bus at its recorded timing (--realtime).

Reads every format python-can's LogReader reads (candump .log, .asc, .blf, .trc, .csv, .db,
.mf4, and .gz of them). Frames the DBC does not know are counted and ignored; E2E failures,
gaps and reordered timestamps are counted and handled by the same code as the live ECU.
A file with no readable CAN frame is an error (exit 2). --engine picks the batch engine
(numba batch ECU, same result), the streaming reference, or the C firmware (c-node: the C
node and core, same result); auto (default) uses batch where the log allows it
(docs/replay.md).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from dbc import CORNERS
from dbc import bus as canbus
from tools.cli import CliError
from tools.cmd_ecu import add_corners_argument, parse_corners
from tools.replay.engine import ENGINES, ReplayResult, build_core, replay_file
from tools.replay.fast import Irregular
from tools.replay.logread import LogReadError, ReadStats
from tools.signals import stop_on_signals

FAILED_BITS = 0x2F  # TF | TFTOC | PDTC | CDTC | TFSLC: statuses worth listing in the summary


def add_subparser(subparsers: Any) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "replay", help="run the ECU over a CAN log (or play it on the bus with --realtime)",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("file", type=Path, metavar="FILE", help="CAN log (.log .asc .blf .trc ...)")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    parser.add_argument("--plot", type=Path, metavar="FILE.png",
                        help="write a figure of health per corner over time")
    parser.add_argument("--calibration", type=Path, default=None, metavar="JSON",
                        help="ECU calibration (default ecu/calibration/default.json)")
    parser.add_argument("--engine", choices=ENGINES, default="auto",
                        help="batch: the numba batch ECU (regular logs only); c: the same "
                             "with the C core of c/ compiled here; streaming: every "
                             "frame through the live node and core; c-node: every frame "
                             "through the C node and core (c/shockbench_node.h, compiled "
                             "here); auto (default): batch "
                             "where the log allows it (docs/replay.md)")
    add_corners_argument(parser)
    parser.add_argument("--check-recorded", action="store_true",
                        help="compare the ECU frames recorded in the log with the replay's "
                             "(exit 1 if any differs)")
    parser.add_argument("--realtime", action="store_true",
                        help="send the log on the bus at its recorded timing instead")
    parser.add_argument("--skip-ecu-outputs", action="store_true",
                        help="--realtime: leave out recorded DAMPER_STATUS / DTC_REPORT frames "
                             "(a live ECU reports instead)")
    parser.add_argument("--with-diagnostics", action="store_true",
                        help="--realtime: also send recorded UDS frames (0x7A2 / 0x7AA / 0x7DF; "
                             "left out by default: a recorded clear would clear a live ECU)")
    parser.add_argument("--skip-s", type=float, default=60.0, metavar="S",
                        help="--realtime: shorten pauses longer than S seconds (default 60)")
    canbus.add_bus_arguments(parser)
    parser.set_defaults(run=run)
    return parser


def _no_frames(stats: ReadStats) -> CliError:
    if stats.first_bad is not None:
        return CliError(f"{stats.path}: no readable CAN frame (first bad {stats.first_bad})")
    if stats.lines_read == 0:
        return CliError(f"{stats.path}: no readable CAN frame (the file is empty)")
    return CliError(f"{stats.path}: no readable CAN frame in {stats.lines_read} lines")


def _check_file(path: Path) -> None:
    if not path.exists():
        raise CliError(f"{path}: no such file")
    if not path.is_file():
        raise CliError(f"{path}: not a file")


def _check_plot_format(path: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    formats = FigureCanvasAgg.get_supported_filetypes()
    if path.suffix and path.suffix.lower().lstrip(".") not in formats:  # none: matplotlib's png
        raise CliError(f"--plot {path}: unknown image format '{path.suffix}' "
                       f"(known: {', '.join(sorted(formats))})")


def run(args: argparse.Namespace) -> int:
    parse_corners(args.corners)  # an impossible coding is named before anything is read
    _check_file(args.file)
    if args.plot is not None:
        _check_plot_format(args.plot)  # before a long replay, not after it
    if args.realtime:
        if args.corners is not None:
            raise CliError("--corners codes the replaying ECU; --realtime only sends the log "
                           "(give --corners to the live `shockbench ecu`)")
        return _run_realtime(args)
    core = build_core(args.calibration, args.corners)
    try:
        result = replay_file(args.file, core=core,
                             keep_outputs=args.check_recorded, keep_recorded=args.check_recorded,
                             engine=args.engine)
    except Irregular as err:
        raise CliError(f"{args.file}: --engine {args.engine} cannot replay this log: {err} "
                       "(use --engine auto or streaming)") from None
    except LogReadError as err:
        raise CliError(str(err)) from None
    except (OSError, UnicodeError) as err:
        raise CliError(f"{args.file}: {err}") from None
    if result.stats.frames_read == 0:
        raise _no_frames(result.stats)
    status = 0
    doc = result.as_json()
    silent = result.corners_without_samples
    if args.check_recorded:
        mismatch = compare_recorded(result)
        doc["recorded_check"] = mismatch
        status = 0 if mismatch["identical"] else 1
    if args.plot is not None:
        from tools.replay.plot import plot_health

        try:
            plot_health(result, args.plot)
        except OSError as err:
            raise CliError(f"--plot {args.plot}: {err.strerror or err}") from None
    if args.json:
        print(json.dumps(doc, indent=2))
    else:
        text = summary_text(result, doc)
        if silent and result.corners and args.corners is None:
            have = ",".join(c for c in CORNERS if c in result.corners)
            text += (f"\n  no samples of {', '.join(silent)}: frame-lost DTCs, and a corner "
                     f"whose axle partner is silent is not judged. If the log comes from a rig "
                     f"or a model without those corners (a quarter car), replay with --corners "
                     f"{have}; on a car they are lost sensors, and coding them away would judge "
                     f"their partners without their strut forces")
        print(text)
    return status


def compare_recorded(result: ReplayResult) -> dict[str, Any]:
    """Recorded ECU frames of the log against the replay's, per id, in order."""
    def by_id(frames: list[Any]) -> dict[int, list[bytes]]:
        out: dict[int, list[bytes]] = {}
        for m in frames:
            out.setdefault(m.arbitration_id, []).append(bytes(m.data))
        return out

    rec, rep = by_id(result.recorded_outputs), by_id(result.outputs)
    compared = differing = 0
    first: str | None = None
    for arb in sorted(set(rec) | set(rep)):
        a, b = rec.get(arb, []), rep.get(arb, [])
        n = min(len(a), len(b))
        compared += n
        for k in range(n):
            if a[k] != b[k]:
                differing += 1
                if first is None:
                    first = f"0x{arb:03X} frame {k}: recorded {a[k].hex()} replay {b[k].hex()}"
    return {"recorded": len(result.recorded_outputs), "replayed": len(result.outputs),
            "compared": compared, "differing": differing, "first_difference": first,
            "identical": differing == 0 and compared > 0}


def summary_text(result: ReplayResult, doc: dict[str, Any]) -> str:
    s = result.stats
    lines = [
        f"{s.path}: {s.frames_read} frames read, {result.frames_used} used by the ECU, "
        f"{result.e2e_errors} E2E errors, {s.malformed_lines} malformed lines, "
        f"{result.unknown_frames} unknown ids, "
        + (f"{result.diagnostic_frames} diagnostic (UDS) frames, "
           if result.diagnostic_frames else "")
        + f"{s.error_frames} error frames, "
        f"{s.timestamps_backwards} timestamps backwards",
        f"  {result.log_duration_s:.1f} s of log, {result.node.get('ticks', 0)} ticks, "
        f"{result.distance_km:.2f} km",
    ]
    if s.first_bad:
        lines.append(f"  first malformed: {s.first_bad}")
    lines += [f"  warning: {w}" for w in doc["warnings"]]
    if not result.corners:
        lines.append("  no corner of ours in this log: no estimate, no DTC")
    for name, c in result.corners.items():
        health = "   --  " if c.health_pct is None else f"{c.health_pct:6.1f} %"
        if c.confirmed_at_s is not None:
            dtc = (f"service damper confirmed at {c.confirmed_at_s:.1f} s "
                   f"({c.distance_km:.2f} km)")
        else:
            dtc = "service damper DTC set" if c.service_damper else "no service-damper DTC"
        lines.append(f"  {name}  health {health}  {c.state:<22} {dtc}")
    failed = [d for d in doc["dtcs"] if d["status"] & FAILED_BITS]
    if doc["dtcs"]:
        lines.append(f"  DTCs: {len(doc['dtcs'])} reported, {len(failed)} failed or pending"
                     + ("" if not failed else ": " + ", ".join(
                         f"{d['code']} status {d['status_hex']}" for d in failed)))
    if "recorded_check" in doc:
        chk = doc["recorded_check"]
        verdict = "identical" if chk["identical"] else f"{chk['differing']} differ"
        lines.append(f"  recorded ECU frames: {chk['compared']} compared, {verdict}"
                     + (f" (first: {chk['first_difference']})" if chk["first_difference"]
                        else ""))
    return "\n".join(lines)


def _run_realtime(args: argparse.Namespace) -> int:
    from tools.replay.realtime import play_realtime

    if args.skip_s <= 0:
        raise CliError(f"--skip-s {args.skip_s:g} must be > 0")
    try:
        bus = canbus.open_bus(args, tx_only=True)
    except canbus.BusError as err:
        raise CliError(str(err)) from None
    stats = ReadStats(str(args.file))
    error: str | None = None
    print(f"shockbench replay: playing {args.file} on {bus.channel_info}", file=sys.stderr,
          flush=True)
    try:
        with stop_on_signals() as stop, canbus.bus_errors(bus):
            played = play_realtime(args.file, bus, stats, skip_ecu_outputs=args.skip_ecu_outputs,
                                   skip_s=args.skip_s, stop=stop,
                                   with_diagnostics=args.with_diagnostics)
    except LogReadError as err:
        raise CliError(str(err)) from None
    except canbus.BusError as err:
        error = str(err)
        played = None
    finally:
        canbus.shutdown_quietly(bus)
    if error:
        print(f"shockbench replay: error: {error}", file=sys.stderr)
        return 1
    if stats.frames_read == 0:
        raise _no_frames(stats)
    assert played is not None
    print(f"shockbench replay: {played.sent} frames sent, {stats.malformed_lines} malformed "
          f"lines, {played.skipped_error_frames} error frames, "
          f"{played.skipped_ecu_outputs} ECU frames and {played.skipped_diagnostics} "
          f"diagnostic frames skipped", file=sys.stderr)
    return 0
