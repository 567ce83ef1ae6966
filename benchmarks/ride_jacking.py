"""Damper jacking on the plant: mean ride travel while driving against the static travel.

    python benchmarks/ride_jacking.py [--suite full] [--jobs 2] [--window-s 30]

Runs the suite's plants (the same runs and seeds as `shockbench eval`), and for every
corner with a ride-height sensor cuts the drive into windows (from 60 s on). Per window:
the ECU's relative-velocity rms sigma (the batch ECU's VRELRMS output, the value the
jacking table is read at), the mean RIDE_HEIGHT travel minus the corner's static travel
(ground truth from the run's load and spring: `tools.evaluation.metrics.stop_clearance_mm`),
and the Gaussian prediction h * -E[F_nom(v)] / Ks, v ~ N(0, sigma)
(`ecu.calibration_design.jacking_force_n`, the nominal curve times the true health).
Prints the mean shift, the prediction and their difference by sigma and by static travel
(the stop's first contact is at 27 mm). The ride sensors' +-1 mm zero offsets average out
over many corners. Static travels beyond 27 mm are left out: there the spring-only static
travel is not the corner's rest position.
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from dbc import CORNERS  # noqa: E402
from tools.evaluation.campaign import RunSpec, ecu_view, suite_runs  # noqa: E402

SIGMA_EDGES_MPS = (0.004, 0.05, 0.10, 0.15, 0.20, 0.30, 0.40, 0.60, 1.2)
STATIC_EDGES_MM = (-30.0, 10.0, 15.0, 20.0, 24.0, 27.0)


def windows(spec: RunSpec, window_s: float) -> list[tuple[float, float, float, float]]:
    """(sigma m/s, mean travel - static mm, predicted mm, static mm) per corner window."""
    from ecu.batch import BatchEcu
    from ecu.calibration_design import VehicleData, jacking_force_n
    from plant.batch import run_batch
    from plant.params import BumpstopParams
    from tools.evaluation.ecurun import default_core
    from tools.evaluation.metrics import stop_clearance_mm

    view = ecu_view(spec, run_batch([spec.scenario()], workers=1)[0])
    if not view.ride_raw:
        return []
    body = np.stack([np.asarray(view.body_raw[c.lower()], np.int64) for c in CORNERS], 1)
    wheel = np.stack([np.asarray(view.wheel_raw[c.lower()], np.int64) for c in CORNERS], 1)
    out = BatchEcu.from_core(default_core()).run(body, wheel, None, cycle_start_after=(0,))
    vd = VehicleData()
    d = spec.as_dict()
    contact_mm = 1e3 * BumpstopParams().free_travel_m
    w = int(window_s * 200)
    rows = []
    for c, name in enumerate(CORNERS):
        travel_mm = np.asarray(view.ride_raw[name.lower()], float) * vd.ride_height_lsb_m * 1e3
        static_mm = contact_mm - stop_clearance_mm(d, name)
        for k0 in range(60 * 200, len(travel_mm) - w + 1, w):
            sigma = float(out.vrel_rms_q6_mmps[k0:k0 + w, c].mean()) / 64000.0
            if sigma < vd.vrel_min_mps:
                continue
            pred = float(jacking_force_n(np.array([sigma]), vd)[0]) / vd.ks_n_per_m[c]
            rows.append((sigma, float(travel_mm[k0:k0 + w].mean()) - static_mm,
                         1e3 * pred * float(spec.health[c]), static_mm))
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--suite", default="full", choices=("quick", "full"))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--window-s", type=float, default=30.0)
    a = ap.parse_args(argv)
    specs = [s for s in suite_runs(a.suite) if s.ride_height]
    rows: list[Any] = []
    with ProcessPoolExecutor(max(1, a.jobs)) as pool:
        for r in pool.map(windows, specs, [a.window_s] * len(specs)):
            rows += r
    x = np.array(rows).reshape(-1, 4)
    print(f"{len(specs)} runs, {len(x)} corner windows of {a.window_s:g} s")
    print("static mm   sigma m/s     n  shift mm  predicted  shift-pred  p10(shift-pred)")
    for s_lo, s_hi in zip(STATIC_EDGES_MM, STATIC_EDGES_MM[1:], strict=False):
        for v_lo, v_hi in zip(SIGMA_EDGES_MPS, SIGMA_EDGES_MPS[1:], strict=False):
            m = ((x[:, 0] >= v_lo) & (x[:, 0] < v_hi) & (x[:, 3] >= s_lo) & (x[:, 3] < s_hi))
            if m.sum() < 5:
                continue
            res = x[m, 1] - x[m, 2]
            print(f"{s_lo:5.0f}-{s_hi:<4.0f} {v_lo:5.3f}-{v_hi:<5.3f} {m.sum():5d} "
                  f"{x[m, 1].mean():+8.2f} {x[m, 2].mean():+9.2f} {res.mean():+10.2f} "
                  f"{np.percentile(res, 10):+10.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
