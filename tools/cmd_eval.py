"""`shockbench eval --suite quick|full [--jobs N] [--out DIR]`: the Monte Carlo campaign of
plant + ECU, measured against the plant's truth; writes DIR/report.md (+ PNG figures),
DIR/report.json and DIR/runs.jsonl (every run). See docs/results.md."""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from tools.cli import CliError


def add_subparser(subparsers: Any) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "eval", help="run the evaluation campaign and write the report",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--suite", choices=("quick", "full"), default="quick",
                   help="quick: 14 runs of 150-200 s (under 2 min on 2 cores); full: 128 runs of "
                        "3-10 min (about 1 CPU-hour)")
    p.add_argument("--jobs", type=int, default=1, metavar="N",
                   help="worker processes (default 1)")
    p.add_argument("--out", type=Path, default=Path("eval-out"), metavar="DIR",
                   help="report directory (default ./eval-out)")
    p.add_argument("--only", metavar="RUN_ID[,RUN_ID]",
                   help="just these runs of the suite (the exact reproduction of a run)")
    p.add_argument("--runs", type=int, metavar="N",
                   help="Monte Carlo draws of the suite (default: the suite's own)")
    p.add_argument("--publish", type=Path, metavar="FILE.md",
                   help="also copy the report to FILE.md (figures to FILE/), e.g. "
                        "docs/results.md")
    p.add_argument("--from-runs", type=Path, metavar="RUNS.jsonl",
                   help="rebuild the report from the runs saved by an earlier campaign "
                        "(DIR/runs.jsonl) instead of running them")
    p.add_argument("--no-ride-height", action="store_true",
                   help="cars without ride-height sensors: the ECU sees the accelerometers "
                        "and the speed only (the same plant runs otherwise)")
    p.add_argument("--calibration", type=Path, metavar="JSON",
                   help="ECU calibration (from `shockbench calibrate`; default "
                        "ecu/calibration/default.json): the campaign of a calibration "
                        "variant. With --from-runs: the calibration those runs had")
    p.add_argument("--ecu", choices=("numba", "c"), default="numba",
                   help="the batch form that runs the ECU core: numba (ecu.batch.BatchEcu, "
                        "the default) or c (c/shockbench_core.h compiled with this machine's "
                        "C compiler: the firmware a C port starts from)")
    p.add_argument("--list", action="store_true", help="print the runs and their commands")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(run=run)
    return p


def _code_version() -> str:
    try:
        root = Path(__file__).resolve().parents[1]
        rev = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
                             capture_output=True, text=True, timeout=5).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--", "ecu",
                                "plant"], capture_output=True, text=True, timeout=5).stdout
        return f"{rev}{' + uncommitted ecu/plant changes' if dirty.strip() else ''}" or "-"
    except (OSError, subprocess.SubprocessError):
        return "-"


def _load_runs(path: Path, specs: list[Any]) -> list[dict[str, Any]]:
    """Saved run results (one JSON object a line), in the order of `specs` (those present)."""
    if not path.is_file():
        raise CliError(f"--from-runs {path}: no such file")
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as err:
        raise CliError(f"--from-runs {path}: not a saved-runs file ({err})") from None
    by_id: dict[str, dict[str, Any]] = {}
    for n, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        try:
            r = json.loads(line)
            by_id[r["run_id"]] = r
        except (ValueError, KeyError, TypeError):
            raise CliError(f"--from-runs {path}:{n}: not a saved run") from None
    out = [by_id[s.run_id] for s in specs if s.run_id in by_id]
    if not out:
        raise CliError(f"--from-runs {path}: none of the suite's runs")
    return out


def _calibration(path: Path | None) -> Any:
    """The ECU calibration of `path` (default: the live ECU's), checked against the bounds of
    the batch ECU the campaign runs: CliError naming the file and the problem."""
    from ecu.calibration_io import CalibrationError
    from tools.evaluation.ecurun import load_calibration

    try:
        cal = load_calibration(path)
    except CalibrationError as err:
        raise CliError(f"--calibration: {err}") from None
    if path is not None:
        from ecu.batch import BatchEcu
        from ecu.core.pipeline import EcuCore

        try:
            BatchEcu.from_core(EcuCore(cal))
        except ValueError as err:
            raise CliError(f"--calibration {path}: the campaign's batch ECU cannot run it "
                           f"({err})") from None
    return cal


def run(args: argparse.Namespace) -> int:
    from tools.evaluation import campaign, report

    if args.jobs < 1:
        raise CliError(f"--jobs must be >= 1, got {args.jobs}")
    if args.runs is not None and args.runs < 0:
        raise CliError(f"--runs must be >= 0, got {args.runs}")
    specs = campaign.suite_runs(args.suite, args.runs)
    if args.no_ride_height:
        specs = [dataclasses.replace(s, ride_height=False) for s in specs]
    if args.only:
        try:
            specs = campaign.select(specs, [r.strip() for r in args.only.split(",")
                                            if r.strip()])
        except ValueError as err:
            raise CliError(str(err)) from None
    calibration = _calibration(args.calibration)
    if args.list:
        for s in specs:
            print(f"{s.run_id} [{s.tag}] {s.reproduce_command(args.suite, args.calibration)}")
        return 0
    if args.out.exists() and not args.out.is_dir():
        raise CliError(f"--out {args.out}: not a directory")
    argv = ["shockbench", "eval", "--suite", args.suite, "--jobs", str(args.jobs),
            "--out", str(args.out)]
    if args.only:
        argv += ["--only", args.only]
    if args.runs is not None:
        argv += ["--runs", str(args.runs)]
    if args.no_ride_height:
        argv.append("--no-ride-height")
    if args.from_runs is not None:
        argv += ["--from-runs", str(args.from_runs)]
    if args.calibration is not None:
        argv += ["--calibration", str(args.calibration)]
    if args.ecu != "numba":
        argv += ["--ecu", args.ecu]
    if args.publish is not None:
        argv += ["--publish", str(args.publish)]
        if not args.publish.parent.is_dir():
            raise CliError(f"--publish {args.publish}: directory {args.publish.parent} "
                           "does not exist")
    if args.ecu == "c" and args.from_runs is None:
        from ecu.c_core import CCoreError, build_library

        try:
            build_library(calibration)
        except CCoreError as err:
            raise CliError(f"--ecu c: {err}") from None
    t0 = time.perf_counter()
    if args.from_runs is not None:
        results = _load_runs(args.from_runs, specs)
    else:
        args.out.mkdir(parents=True, exist_ok=True)
        with (args.out / "runs.jsonl").open("w") as sink:
            def save(r: dict[str, Any]) -> None:
                sink.write(json.dumps(r) + "\n")
                sink.flush()

            results = campaign.run_campaign(specs, args.suite, jobs=args.jobs,
                                            progress=not args.no_progress, on_result=save,
                                            calibration_file=args.calibration,
                                            ecu_form=args.ecu)
    wall = time.perf_counter() - t0
    meta = {"suite": args.suite, "command": " ".join(argv),
            "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
            "code": f"{_code_version()}; ECU sha256 " + ", ".join(
                sorted({str(r.get("ecu_sha256", "not recorded")) for r in results})),
            "jobs": args.jobs, "wall_s": round(wall, 1),
            "ecu_batch_form": "/".join(sorted({str(r.get("ecu_form", "numba")) for r in results})),
            "calibration": str(args.calibration) if args.calibration is not None
            else "ecu/calibration/default.json"}
    rep = report.build(results, meta, calibration)
    try:
        md = report.write(rep, results, args.out)
    except OSError as err:
        raise CliError(f"--out {args.out}: {err.strerror or err}") from None
    if args.publish is not None:
        try:
            report.publish(md, args.publish)
        except OSError as err:
            raise CliError(f"--publish {args.publish}: {err.strerror or err}") from None
    t = rep["targets"]
    print(f"{len(results)} runs in {wall:.0f} s -> {md}", file=sys.stderr)
    for k, v in t.items():
        print(f"  {k}: {v['value']} (target {v['target']}) {'ok' if v['pass'] else 'MISSED'}",
              file=sys.stderr)
    return 0
