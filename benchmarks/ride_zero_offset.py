"""A zero offset common to every ride-height sensor: how many false WORN windows it gives.

    python benchmarks/ride_zero_offset.py [--jobs 2]   (about 2.5 min on 2 cores)

Every damper at h = 0.9, fronts 620 kg and rears 526 kg (the strict xfail's car in
tests/test_ride_height_verdicts.py), seed 14, 150 s, on classes A-D with 0, 100 and 150 N of
strut friction. The streaming estimator (`tests/estimator_drive.py`, fed as the ECU node
feeds it) gets the plant's RIDE_HEIGHT values plus one offset on every corner: 0, -20, -35
and -50 mm (reading extended, i.e. light). Printed per run: the share of time the plant's
bumpstops carry force (truth, mean of the corners) and, per offset, the WORN windows of the
150 one-second windows on each corner (FL FR RL RR). The estimator alone, without the
ride-height monitor: the monitor passes an offset (it moves with the travel), so the ECU
gives the same verdicts (docs/estimator.md, "Ride-height plausibility").
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

OFFSETS_MM = (0.0, -20.0, -35.0, -50.0)
RAW_PER_MM = 20  # RIDE_HEIGHT raw unit 0.05 mm
RUNS = tuple((cls, speed, friction) for cls, speed in (("A", 60.0), ("B", 80.0), ("C", 70.0),
                                                       ("C", 100.0), ("D", 40.0))
             for friction in (0.0, 100.0, 150.0))


def one(run_spec: tuple[str, float, float]) -> tuple[tuple[str, float, float], float,
                                                     list[list[int]]]:
    from ecu.calibration_io import load_calibration
    from ecu.core.estimator import WORN
    from plant.scenario import Scenario
    from plant.sim import run
    from tests.estimator_drive import drive

    cls, speed, friction = run_spec
    r = run(Scenario(road_class=cls, speed_kph=speed, duration_s=150.0, seed=14, model="full",
                     sensor="mems", health=(0.9, 0.9, 0.9, 0.9),
                     load_kg=(620.0, 620.0, 526.0, 526.0), friction_n=friction))
    contact = float(np.mean([(np.asarray(r.truth[f"bumpstop_force_{c}_n"]) > 0).mean()
                             for c in r.corners]))
    cal = load_calibration()
    worn = []
    for off in OFFSETS_MM:
        states = drive(r, cal, int(off * RAW_PER_MM), 200)[1]
        worn.append((states == WORN).sum(axis=0).tolist())
    return run_spec, contact, worn


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--jobs", type=int, default=1)
    args = parser.parse_args()
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        results = list(pool.map(one, RUNS))
    print("class  km/h  friction N  contact %  " + "  ".join(
        f"WORN windows at {off:g} mm" for off in OFFSETS_MM))
    runs_with_false = {off: 0 for off in OFFSETS_MM}
    for (cls, speed, friction), contact, worn in results:
        cells = "  ".join(f"{'/'.join(str(w) for w in row):>17}" for row in worn)
        print(f"{cls:>5}  {speed:4.0f}  {friction:10.0f}  {100 * contact:9.1f}  {cells}")
        for off, row in zip(OFFSETS_MM, worn, strict=True):
            runs_with_false[off] += any(row)
    print(f"runs with a false WORN window (of {len(RUNS)}): " + ", ".join(
        f"{off:g} mm {n}" for off, n in runs_with_false.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
