"""`shockbench dbc`: the CAN matrix, with --stats its worst-case bus load, with --c-source the
C code of a firmware's receive and transmit path."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from dbc import DBC_PATH, busload, load_database
from dbc.e2e import data_id_base
from tools.cli import CliError

MAX_LOAD_PCT = 35.0


def add_subparser(subparsers: Any) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "dbc",
        help="show the CAN matrix and its worst-case bus load",
        description=f"Show the messages of {DBC_PATH.name}; --stats prints the worst-case "
        "bus load of all cyclic traffic (classic frames, worst-case bit stuffing), including "
        "the DTC_REPORT burst of all DTCs once per second.",
    )
    parser.add_argument("--stats", action="store_true", help="print the worst-case bus load")
    parser.add_argument("--json", action="store_true", help="machine-readable output")
    parser.add_argument(
        "--c-source", type=Path, default=None, metavar="DIR",
        help="write cantools' generated pack/unpack code (shockbench.h, shockbench.c) and the "
        "E2E data IDs (shockbench_e2e_ids.h) into DIR, for c/shockbench_node.h",
    )
    parser.add_argument(
        "--dtc-total", type=int, default=None, metavar="N",
        help="DTC_REPORT frames per burst (default: the ECU's DTC table, else 16)",
    )
    parser.add_argument(
        "--max-load-pct", type=float, default=MAX_LOAD_PCT, metavar="PCT",
        help=f"exit 1 if the load exceeds PCT (default {MAX_LOAD_PCT:g})",
    )
    parser.set_defaults(run=run)
    return parser


def _matrix() -> list[dict[str, Any]]:
    rows = []
    for msg in load_database().messages:
        rows.append({
            "name": msg.name,
            "id": msg.frame_id,
            "dlc": msg.length,
            "cycle_ms": msg.cycle_time,
            "senders": list(msg.senders),
            "e2e_data_id": data_id_base(msg.name),
            "signals": [s.name for s in msg.signals],
        })
    return rows


def _write_c_source(out_dir: Path) -> int:
    from dbc.c_source import write_c_sources

    if out_dir.exists() and not out_dir.is_dir():
        raise CliError(f"--c-source {out_dir}: not a directory")
    try:
        paths = write_c_sources(out_dir)
    except OSError as err:
        raise CliError(f"--c-source {out_dir}: {err.strerror or err}") from None
    for path in paths:
        print(path)
    return 0


def run(args: argparse.Namespace) -> int:
    if args.c_source is not None:
        return _write_c_source(args.c_source)
    if args.dtc_total is not None and not 0 <= args.dtc_total <= 255:
        raise CliError(f"--dtc-total {args.dtc_total} out of range 0..255 (DTC_TOTAL is 8 bits)")
    if not args.stats:
        rows = _matrix()
        if args.json:
            print(json.dumps({"dbc": str(DBC_PATH), "messages": rows}, indent=2))
        else:
            for r in rows:
                print(
                    f"0x{r['id']:03X} {r['name']:<18} DLC {r['dlc']} {r['cycle_ms']:>5} ms "
                    f"{','.join(r['senders']):<6} E2E id {r['e2e_data_id']:>3}  "
                    + " ".join(r["signals"])
                )
        return 0
    load = busload.bus_load(load_database(), dtc_burst=args.dtc_total)
    if args.json:
        print(json.dumps({
            "bitrate_bps": load.bitrate_bps,
            "bits_per_s": load.bits_per_s,
            "load_pct": load.load_pct,
            "messages": [m._asdict() for m in load.messages],
        }, indent=2))
    else:
        print(busload.format_table(load))
    if load.load_pct > args.max_load_pct:
        print(f"worst-case bus load {load.load_pct:.2f} % exceeds {args.max_load_pct:g} %")
        return 1
    return 0
