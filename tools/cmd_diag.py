"""`shockbench diag`: a UDS tester (ISO 14229-1 over ISO-TP) for the running ECU.

    shockbench diag dtcs [--all | --mask 0x09] [--counters] [--freeze-frames] [--json]
    shockbench diag clear [--dtc C1A00-92]
    shockbench diag status [--json]
    shockbench diag reset [--soft]

`dtcs` reads the DTCs whose status has a bit of the mask set (default 0x2F: failed now,
this cycle, pending, confirmed or since the last clear), or every supported DTC with
--all; --counters adds each one's failed / passed / aging operation cycles and its
occurrences; --freeze-frames each one's snapshot records (the corner when its test first
and last failed: time, speed, damper status, load, raw sensor counts). `clear` is
ClearDiagnosticInformation for all groups, or for the one DTC of --dtc. `status` reads
each corner's damper state, health and confidence, what its verdict rests on (the load
estimate, the ride-height load, the time near the bumpstop) and the ECU's software version.
`reset` is ECUReset (hard, or soft with --soft): the ECU saves its DTC memory and
restarts from it. Exit 1 when the ECU does not answer or refuses (the negative response
code is named).
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

import udsoncan.exceptions

from dbc import CORNERS
from dbc import bus as canbus
from tools.cli import CliError, int_in_range
from tools.cmd_ecu import add_uds_id_arguments

DEFAULT_MASK = 0x2F  # TF | TFTOC | PDTC | CDTC | TFSLC


def add_subparser(subparsers: Any) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "diag", help="read and clear the ECU's DTCs over UDS",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("action", choices=("dtcs", "clear", "status", "reset"))
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--mask", type=_mask, default=DEFAULT_MASK, metavar="BYTE",
                       help=f"status mask for dtcs (default {DEFAULT_MASK:#04x})")
    group.add_argument("--all", action="store_true", help="dtcs: every supported DTC")
    parser.add_argument("--counters", action="store_true",
                        help="dtcs: each DTC's operation-cycle counters and occurrences "
                        "(extended data)")
    parser.add_argument("--freeze-frames", action="store_true",
                        help="dtcs: each DTC's snapshot records (first and latest failure)")
    parser.add_argument("--dtc", type=_dtc, metavar="CODE",
                        help="clear: only this DTC (C1A00-92 or 0x5A0092)")
    parser.add_argument("--soft", action="store_true", help="reset: a soft reset (0x03)")
    parser.add_argument("--timeout-s", type=float, default=2.0,
                        help="response timeout (default 2 s)")
    parser.add_argument("--json", action="store_true", help="machine-readable output")
    add_uds_id_arguments(parser)
    canbus.add_bus_arguments(parser)
    parser.set_defaults(run=run)
    return parser


_mask = int_in_range("a one-byte status mask", 0, 0xFF, "0x08")  # argparse type


def _dtc(text: str) -> int:
    from tools.dashboard.dtc import parse_dtc

    try:
        return parse_dtc(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def run(args: argparse.Namespace) -> int:
    from tools.diag_client import connect

    if args.timeout_s <= 0:
        raise CliError(f"--timeout-s {args.timeout_s}: must be > 0")
    if args.dtc is not None and args.action != "clear":
        raise CliError("--dtc goes with clear")
    if (args.counters or args.freeze_frames) and args.action != "dtcs":
        raise CliError("--counters and --freeze-frames go with dtcs")
    if args.soft and args.action != "reset":
        raise CliError("--soft goes with reset")
    try:
        bus = canbus.open_bus(args, autostart=False)
    except canbus.BusError as err:
        raise CliError(str(err)) from None
    try:
        with connect(bus, args.uds_request_id, args.uds_response_id, args.timeout_s) as t:
            result = _ACTIONS[args.action](t, args)
    except udsoncan.exceptions.TimeoutException:
        print(f"shockbench diag: error: no response to a request on {args.uds_request_id:#05x} "
              f"within {args.timeout_s:g} s (is `shockbench ecu` on this bus?)",
              file=sys.stderr)
        return 1
    except udsoncan.exceptions.NegativeResponseException as err:
        r = err.response
        print(f"shockbench diag: error: the ECU refused: {r.code_name} ({r.code:#04x})",
              file=sys.stderr)
        return 1
    except (udsoncan.exceptions.InvalidResponseException,
            udsoncan.exceptions.UnexpectedResponseException) as err:
        print(f"shockbench diag: error: bad response: {err}", file=sys.stderr)
        return 1
    finally:
        canbus.shutdown_quietly(bus)
    if args.json:
        print(json.dumps(result))
    else:
        print(_text(args.action, result))
    return 0


def _dtcs(t: Any, args: argparse.Namespace) -> dict[str, Any]:
    records = t.supported() if args.all else t.dtcs(args.mask)
    if args.counters:
        records = [t.with_counters(r) for r in records]
    if args.freeze_frames:
        records = [t.with_freeze_frames(r) for r in records]
    return {"mask": None if args.all else args.mask, "dtcs": [r.as_dict() for r in records]}


def _clear(t: Any, args: argparse.Namespace) -> dict[str, Any]:
    from ecu.uds_server import CLEAR_ALL_GROUPS
    from tools.dashboard.dtc import dtc_text

    t.clear(CLEAR_ALL_GROUPS if args.dtc is None else args.dtc)
    return {"cleared": "all" if args.dtc is None else dtc_text(args.dtc),
            "remaining": t.count(DEFAULT_MASK)}


def _status(t: Any, args: argparse.Namespace) -> dict[str, Any]:
    corners = {}
    for c, name in enumerate(CORNERS):
        body, wheel, ride = t.sensor_counts(c)
        corners[name] = {**t.corner_status(c).as_dict(), **t.corner_load(c).as_dict(),
                         "body_counts": body, "wheel_counts": wheel, "ride_height_mm": ride / 20}
    cycle, ticks, speed = t.cycle_time()
    return {"operation_cycle": cycle, "time_in_cycle_s": ticks / 200,
            "speed_kph": None if speed == 0xFFFF else speed / 128,
            "software_version": t.software_version(), "corners": corners}


def _reset(t: Any, args: argparse.Namespace) -> dict[str, Any]:
    t.reset(soft=args.soft)
    return {"reset": "soft" if args.soft else "hard"}


_ACTIONS = {"dtcs": _dtcs, "clear": _clear, "status": _status, "reset": _reset}


def _text(action: str, result: dict[str, Any]) -> str:
    if action == "reset":
        return f"ECU reset ({result['reset']}); it restarts from its stored DTC memory"
    if action == "clear":
        what = "DTCs" if result["cleared"] == "all" else f"DTC {result['cleared']}"
        return f"{what} cleared; {result['remaining']} with a failed status bit now"
    if action == "status":
        speed = "-" if result["speed_kph"] is None else f"{result['speed_kph']:.1f}"
        lines = [f"{result['software_version']}; operation cycle {result['operation_cycle']} "
                 f"since the clear, {result['time_in_cycle_s']:.1f} s in, {speed} km/h"]
        for name, s in result["corners"].items():
            ride = (f"{s['ride_load_kg']} kg" if s["ride_load_kg"] else
                    "not used" if s["ride_trusted"] else "not trusted")
            lines.append(f"{name}: {s['state']:<16} health {s['health']:.3f}  confidence "
                         f"{s['confidence']:.0%}  vrel rms {s['vrel_rms_mmps']:.1f} mm/s  "
                         f"load {s['load_estimate_kg'] or '-'} kg (ride: {ride})  "
                         f"near stop {s['near_stop']:.0%}  counts body {s['body_counts']} "
                         f"wheel {s['wheel_counts']}")
        return "\n".join(lines)
    rows = result["dtcs"]
    if not rows:
        return "no DTC matches the status mask"
    lines = []
    for r in rows:
        where = f"{r['kind']} {r['corner']}" if r["corner"] else r["kind"]
        line = f"{r['dtc']}  {where:<20} status {r['status']:#04x}  {', '.join(r['status_bits'])}"
        if "failed_cycles" in r:
            line += (f"  (failed {r['failed_cycles']}, passed {r['passed_cycles']}, "
                     f"aging {r['aging_cycles']} cycles; {r['occurrences']} occurrences)")
        lines.append(line)
        for f in r.get("freeze_frames", ()):
            speed = "-" if f["speed_kph"] is None else f"{f['speed_kph']:.1f}"
            lines.append(f"    {f['record']:<6} cycle {f['operation_cycle']} at "
                         f"{f['time_in_cycle_s']:.2f} s, {speed} km/h: {f['state']}, health "
                         f"{f['health']:.3f}, confidence {f['confidence']:.0%}, vrel rms "
                         f"{f['vrel_rms_mmps']:.1f} mm/s, load {f['load_estimate_kg'] or '-'} kg, "
                         f"near stop {f['near_stop']:.0%}; counts body {f['body_counts']} "
                         f"wheel {f['wheel_counts']}, ride {f['ride_height_mm']:.2f} mm")
        if "freeze_frames" in r and not r["freeze_frames"]:
            lines.append("    no freeze frame stored")
    return "\n".join(lines)
