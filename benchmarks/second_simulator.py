"""The ECU on data from a second, independent simulator (`tests/second_sim.py`).

    python benchmarks/second_simulator.py [--stress [--heavy]] [--seed-offset N] [--jobs 2]
                                          [--max-s 600] [--calibration JSON] [--out FILE.json]
                                          [--ride-height] [--scale-tol T] [--ecu c]

Every class A-D at 30, 60, 100 and 130 km/h, front loads 500, 566 and 640 kg (rears at the
same fraction of their 480 kg design load), strut friction 0, 80 or 150 N (cycled), damper
health per corner in rotation over 1.0 ... 0.5: 48 runs of four independent quarter cars,
each as long as 10 km or `--max-s`, whichever is shorter. The readings go through the same
resampling and quantisation as `shockbench import-csv` (500 Hz -> 200 Hz, 1/2048 g), then
the batch ECU (bit-identical to the live one); the metrics are the evaluation campaign's
(`tools.evaluation.metrics`). Prints the targets and one line per missed or wrong corner.

`--ride-height`: the ECU also gets RIDE_HEIGHT values, made here from the second
simulator's own suspension travel by a sensor model written for this script (not the
plant's): a zero offset uniform in +-1 mm per corner, 0.1 mm rms white noise, 0.05 mm
steps, 12-bit saturation, sampled every 4th tick and fresh on the next (as the live node).

`--scale-tol T`: every body and wheel accelerometer gets a sensitivity error drawn
uniformly in +-T (seeded per run and corner; 0.02 is the plant's MEMS tolerance). Without
it the second simulator's sensors have none.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ecu.calibration_io import load_calibration  # noqa: E402
from tests import second_sim  # noqa: E402
from tools import csv_import  # noqa: E402
from tools.evaluation import metrics  # noqa: E402
from tools.evaluation.ecurun import default_core, run_ecu  # noqa: E402

CLASSES = "ABCD"
SPEEDS_KPH = (30.0, 60.0, 100.0, 130.0)
FRONT_LOADS_KG = (500.0, 566.0, 640.0)
STRESS_FRONT_LOADS_KG = (600.0, 620.0, 640.0, 660.0)
HEAVY_FRONT_LOADS_KG = (660.0, 680.0, 700.0, 700.0)  # on their stops: the stiffened band
FRICTIONS_N = (0.0, 80.0, 150.0)
HEALTHS = (1.0, 0.9, 0.75, 0.7, 0.5, 0.95, 0.8, 0.6)
CORNERS = ("fl", "fr", "rl", "rr")


def runs(max_s: float, stress: bool = False, seed_offset: int = 0,
         heavy: bool = False) -> list[dict[str, Any]]:
    """The grid; `stress`: every damper at h = 0.9 and heavy fronts (false-alarm check);
    `heavy` with `stress`: fronts of 660-700 kg, resting on their bumpstops."""
    out = []
    loads = (HEAVY_FRONT_LOADS_KG if heavy else STRESS_FRONT_LOADS_KG) if stress else (
        FRONT_LOADS_KG)
    for k, (cls, kph, load) in enumerate(itertools.product(CLASSES, SPEEDS_KPH, loads)):
        healths = [0.9] * 4 if stress else [HEALTHS[(k + j) % len(HEALTHS)] for j in range(4)]
        out.append({"run": f"2nd-{k:02d}", "road_class": cls, "speed_kph": kph,
                    "load_front_kg": load, "friction_n": FRICTIONS_N[(k // 3) % 3],
                    "health": dict(zip(CORNERS, healths, strict=True)),
                    "duration_s": min(max_s, 10.0 / kph * 3600.0),
                    "seed": (8000 if stress else 7000) + seed_offset + k})
    return out


RIDE_LSB_M = 0.00005


def ride_raw(travel_m: dict[str, np.ndarray], n: int, seed: int) -> dict[str, np.ndarray]:
    """RIDE_HEIGHT raw counts at 200 Hz (n ticks) from the travel (extension positive) at
    the second simulator's 500 Hz: compression from the design position, with the sensor
    errors of the module docstring."""
    out = {}
    for k, c in enumerate(CORNERS):
        if c not in travel_m:
            continue
        rng = np.random.default_rng([seed, 0x5248, k])
        t500 = np.arange(travel_m[c].size) / second_sim.OUT_RATE_HZ
        comp = -np.interp(np.arange(n) / 200.0, t500, travel_m[c])
        comp += rng.uniform(-0.001, 0.001) + 0.0001 * rng.standard_normal(n)
        out[c] = np.clip(np.round(comp / RIDE_LSB_M), -2048, 2047).astype(np.int16)
    return out


@dataclasses.dataclass
class _WithRide:
    body_raw: dict[str, np.ndarray]
    wheel_raw: dict[str, np.ndarray]
    speed_kph: np.ndarray
    ride_raw: dict[str, np.ndarray]


def scale_errors(seed: int, tol: float) -> dict[str, dict[str, float]]:
    """Per corner the body and wheel sensitivity errors, uniform in +-tol (0 if tol = 0)."""
    out = {}
    for k, c in enumerate(CORNERS):
        e = np.random.default_rng([seed, 0x5CA1E, k]).uniform(-tol, tol, 2) if tol else (0, 0)
        out[c] = {"body_scale_error": float(e[0]), "wheel_scale_error": float(e[1])}
    return out


def simulate(run: dict[str, Any], ride_height: bool = False
             ) -> tuple[second_sim.Drive, second_sim.DriveSignals, Any]:
    """(drive, signals, ECU input) of one grid run: the second simulator's readings
    resampled and quantised like `shockbench import-csv`, with RIDE_HEIGHT values when
    `ride_height`."""
    drive = second_sim.Drive(road_class=run["road_class"], speed_kph=run["speed_kph"],
                             duration_s=run["duration_s"], seed=run["seed"])
    rear_load = run["load_front_kg"] * second_sim.REAR_MS_DESIGN_KG / second_sim.MS_DESIGN_KG
    scales = scale_errors(run["seed"], run.get("scale_tol", 0.0))
    corners = {
        c: (second_sim.Corner(health=h, load_kg=run["load_front_kg"],
                              friction_n=run["friction_n"], **scales[c])
            if c[0] == "f" else
            second_sim.rear_corner(health=h, load_kg=rear_load, friction_n=run["friction_n"],
                                   **scales[c]))
        for c, h in run["health"].items()
    }
    sig = second_sim.simulate_drive(drive, corners)
    samples = csv_import.to_bus_samples(second_sim.measured(sig))
    if not ride_height:
        return drive, sig, samples
    return drive, sig, _WithRide(samples.body_raw, samples.wheel_raw, samples.speed_kph,
                                 ride_raw(sig.travel_m, len(samples.speed_kph), run["seed"]))


def one(run: dict[str, Any], calibration: Path | None = None,
        ride_height: bool = False, ecu_form: str = "numba") -> dict[str, Any]:
    drive, sig, ecu_in = simulate(run, ride_height)
    core = default_core(load_calibration(calibration)) if calibration is not None else None
    trace = run_ecu(ecu_in, core, batch=True, batch_form=ecu_form)
    m = metrics.run_metrics(trace, ecu_in.speed_kph, [run["health"][c] for c in CORNERS])
    rear_kg = run["load_front_kg"] * second_sim.REAR_MS_DESIGN_KG / second_sim.MS_DESIGN_KG
    for c, row in zip(CORNERS, m["corners"], strict=True):  # static clearance to the stop
        static_m = float(np.median(sig.travel_m[c]))
        row["static_clearance_mm"] = round((static_m + drive.stop_gap_compression_m) * 1e3, 1)
        row["load_kg"] = run["load_front_kg"] if c[0] == "f" else rear_kg
    return {"run_id": run["run"], "spec": run, "metrics": m}


def summary(results: list[dict[str, Any]], calibration: Path | None = None) -> dict[str, Any]:
    """The campaign's target metrics (`tools.evaluation.metrics`) over every corner; load
    DTCs against the calibrated load range of `calibration` (default: the shipped one)."""
    rows = []
    for r in results:
        for c in r["metrics"]["corners"]:
            rows.append({**c, "run_id": r["run_id"], "road_class": r["spec"]["road_class"],
                         "speed_kph": r["spec"]["speed_kph"],
                         "load_front_kg": r["spec"]["load_front_kg"],
                         "friction_n": r["spec"]["friction_n"],
                         "distance_km": r["metrics"]["distance_km"],
                         "driving_s": r["metrics"]["driving_s"]})
    errors = metrics.error_by(rows, lambda r: "all")["all"]
    cal = load_calibration(calibration)
    return {
        "corners": len(rows),
        "false_alarms": metrics.false_alarms(rows),
        "detection": metrics.detection_target(rows, classes=CLASSES),
        "valid_error_p95": errors["samples_p95"],
        "valid_error_p95_by_class": {c: e["samples_p95"] for c, e in
                                     metrics.error_by(rows, lambda r: r["road_class"]).items()},
        "load_dtcs": metrics.load_dtcs(rows, cal.ms_min_kg, cal.ms_max_kg),
        "state_share_pct": {s: round(100 * v, 1)
                            for s, v in metrics.state_time_share(rows).items()},
        "rows": rows,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--max-s", type=float, default=600.0)
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--calibration", type=Path, default=None, metavar="JSON",
                        help="ECU calibration (default ecu/calibration/default.json)")
    parser.add_argument("--stress", action="store_true",
                        help="false-alarm stress grid: every damper at h = 0.9, fronts "
                        "600-660 kg (64 runs)")
    parser.add_argument("--seed-offset", type=int, default=0, metavar="N",
                        help="added to every run's seed: another draw of the same grid")
    parser.add_argument("--heavy", action="store_true",
                        help="with --stress: fronts 660-700 kg, on their bumpstops")
    parser.add_argument("--ride-height", action="store_true",
                        help="the ECU also gets ride heights (see the module docstring)")
    parser.add_argument("--ecu", choices=("numba", "c"), default="numba",
                        help="the batch form that runs the ECU core: numba (default) or c "
                        "(c/shockbench_core.h compiled here, ecu.c_core)")
    parser.add_argument("--scale-tol", type=float, default=0.0, metavar="T",
                        help="accelerometer sensitivity errors uniform in +-T (default 0)")
    args = parser.parse_args()
    if args.heavy and not args.stress:
        parser.error("--heavy needs --stress")
    if not 0.0 <= args.scale_tol < 0.5:
        parser.error(f"--scale-tol must be in [0, 0.5), got {args.scale_tol:g}")
    if args.ecu == "c":
        from ecu.c_core import build_library

        build_library(load_calibration(args.calibration))  # once, before the workers
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.jobs) as pool:
        grid = [{**r, "scale_tol": args.scale_tol}
                for r in runs(args.max_s, args.stress, args.seed_offset, args.heavy)]
        results = list(pool.map(one, grid, [args.calibration] * len(grid),
                                [args.ride_height] * len(grid), [args.ecu] * len(grid)))
    s = summary(results, args.calibration)
    print(f"{len(results)} runs, {s['corners']} corners, {time.perf_counter() - t0:.0f} s")
    fa, det = s["false_alarms"], s["detection"]
    print(f"false service damper (h >= 0.9): {fa['false_dtcs']} of {fa['healthy_corners']}")
    print(f"detected (h <= 0.75, within 10 km or the run): {det['detected']} of "
          f"{det['corners']}, median {det['distance_p50_km']} km")
    p95 = s["valid_error_p95"]
    print(f"valid-estimate error p95 (every valid 1 s sample): "
          f"{'-' if p95 is None else f'{p95:.3f}'}; by class {s['valid_error_p95_by_class']}")
    print(f"state time share %: {s['state_share_pct']}")
    print(f"sensor DTCs confirmed (accelerometers, ride heights; none is faulty): "
          f"{sum(bool(r['sensor_dtc']) for r in s['rows'])} of {s['corners']} corners")
    print("load DTCs confirmed: " + "; ".join(
        f"{v['with_load_dtc']} of {v['corners']} corners {k}" for k, v in s["load_dtcs"].items()))
    for r in s["rows"]:
        wrong = r["false_dtc"] or (r["health_true"] <= 0.75 and not r["confirmed"])
        if wrong:
            print(f"  {r['run_id']} {r['corner']} {r['road_class']} {r['speed_kph']:.0f} km/h "
                  f"front {r['load_front_kg']:.0f} kg {r['friction_n']:.0f} N "
                  f"clearance {r['static_clearance_mm']} mm h {r['health_true']} "
                  f"-> {r['final_state']} {r['final_health']}")
    if args.out is not None:
        s["rows"] = [{k: v for k, v in r.items() if k != "series"} for r in s["rows"]]
        args.out.write_text(json.dumps(s, indent=1, default=float) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
