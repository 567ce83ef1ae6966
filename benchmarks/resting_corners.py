"""What the WORN decision reads on corners that rest on their bumpstop.

    python benchmarks/resting_corners.py [--jobs 2] [--no-stop-damping] [--second-sim]
        [--seed-offset N] [--calibration JSON]

(On 2 cores: 6 min; 12 min with --no-stop-damping; 9-10 min with --second-sim.)

A corner whose settled ride mean lies at or beyond the stop's first contact is judged only
for WORN, at the heaviest plausible load (docs/estimator.md, "At the stop"). Its WORN
health `hw` is the raw health rescaled by `ms_worn_ref_stiff_kg / ms_est`: proportional to
the damper coefficient over the sprung mass, whatever share of the stiffness the spring
and hinge terms take. This script runs the streaming `DamperEstimator` over every suite
run with a corner at or past its stop (ground truth: static clearance < 0), samples each
corner's `hw_ema` once a second and keeps the seconds after 120 s in which the ECU itself
takes the corner as resting on its stop. Per corner: the median and the lowest `hw`.
Grouped by true health (worn h <= 0.75, marginal, healthy h >= 0.9), and each worn corner
on its own line.

- `--no-stop-damping`: the same cars with jounce bumpers without their contact damping
  (benchmarks/what_if.py's variant of that name), paired with the cars as drawn.
- `--second-sim`: the second simulator's heavy stress grid instead (fronts of 660-700 kg
  on their 40 N/mm stops, no stop damping, every h = 0.9; `second_simulator.py --stress
  --heavy --ride-height`).
"""

from __future__ import annotations

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import second_simulator  # noqa: E402  (benchmarks/, this script's directory)
import what_if  # noqa: E402
from velocity_phase import _plant_view  # noqa: E402

from ecu.calibration_io import load_calibration  # noqa: E402
from ecu.core.estimator import WORN, DamperEstimator  # noqa: E402
from tools.evaluation.campaign import RunSpec, suite_runs  # noqa: E402
from tools.evaluation.ecurun import _counts, ride_inputs  # noqa: E402
from tools.evaluation.metrics import stop_clearance_mm  # noqa: E402

CORNERS = ("FL", "FR", "RL", "RR")
SETTLE_S = 120
MIN_RESTING_S = 30
HEALTH_GROUPS = (("worn, h <= 0.75", 0.0, 0.755), ("marginal", 0.755, 0.895),
                 ("healthy, h >= 0.9", 0.895, 9.0))


def hw_per_second(ecu_in: Any, calibration: Path | None) -> list[list[tuple[float, bool, bool]]]:
    """Per second and corner: (hw, resting on the stop, WORN) of the streaming estimator."""
    body = list(zip(*_counts(ecu_in, "body_raw"), strict=True))  # per tick, FL..RR
    wheel = list(zip(*_counts(ecu_in, "wheel_raw"), strict=True))
    n = len(body)
    ride = ride_inputs(ecu_in, n)
    if ride is None:
        raise ValueError("resting corners need ride heights: the run has none")
    ride_s12, fresh = ride[0].tolist(), ride[1].tolist()
    est = DamperEstimator(load_calibration(calibration))
    ok = (True,) * 4
    out = []
    for k in range(n):
        est.step(body[k], wheel[k], ok, tuple(ride_s12[k]), tuple(fresh[k]))
        if (k + 1) % 200 == 0:  # 200 Hz ticks
            out.append([(est.hw_ema_uq15[c] / 32768, est._rh_on_stop(c), est.state[c] == WORN)
                        for c in range(4)])
    return out


def corner_rows(per_s: list[list[tuple[float, bool, bool]]]) -> list[dict[str, Any] | None]:
    """Per corner the median and lowest hw over its resting seconds after SETTLE_S (None
    for a corner resting less than MIN_RESTING_S)."""
    rows: list[dict[str, Any] | None] = []
    for c in range(4):
        hw = [s[c][0] for s in per_s[SETTLE_S:] if s[c][1]]
        worn = sum(s[c][2] for s in per_s[SETTLE_S:] if s[c][1])
        rows.append({"hw_median": float(np.median(hw)), "hw_min": min(hw), "worn_s": worn,
                     "resting_s": len(hw)} if len(hw) >= MIN_RESTING_S else None)
    return rows


def _suite_one(job: tuple[RunSpec, bool, Path | None]) -> tuple[str, list[dict[str, Any] | None]]:
    spec, no_stop_damping, calibration = job
    if no_stop_damping:
        spec = what_if.no_stop_damping(spec)
    return spec.run_id, corner_rows(hw_per_second(_plant_view(spec), calibration))


def _second_one(job: tuple[dict[str, Any], Path | None]) -> tuple[str, list[dict[str, Any] | None]]:
    run, calibration = job
    _, _, ecu_in = second_simulator.simulate(run, ride_height=True)
    return run["run"], corner_rows(hw_per_second(ecu_in, calibration))


def _summary(label: str, rows: list[dict[str, Any]]) -> str:
    med = np.array([r["hw_median"] for r in rows])
    low = np.array([r["hw_min"] for r in rows])
    return (f"  {label:20s} {len(rows):3d} corners; median hw min {med.min():.3f} "
            f"p50 {np.median(med):.3f} max {med.max():.3f}; lowest hw {low.min():.3f}; "
            f"with WORN seconds {sum(r['worn_s'] > 0 for r in rows)}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--no-stop-damping", action="store_true")
    ap.add_argument("--second-sim", action="store_true")
    ap.add_argument("--seed-offset", type=int, default=0, help="with --second-sim")
    ap.add_argument("--calibration", type=Path, default=None, metavar="JSON")
    args = ap.parse_args(argv)
    if args.jobs < 1:
        ap.error("--jobs must be >= 1")
    if args.no_stop_damping and args.second_sim:
        ap.error("--no-stop-damping is a plant variant: the second simulator's stop has none")
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        if args.second_sim:
            grid = second_simulator.runs(600.0, stress=True, seed_offset=args.seed_offset,
                                         heavy=True)
            second = list(pool.map(_second_one, [(r, args.calibration) for r in grid]))
            rows = [r for _, corners in second for r in corners if r is not None]
            print(f"second simulator, heavy stress grid (seeds +{args.seed_offset}), "
                  f"every h = 0.9: {len(grid)} runs, {time.perf_counter() - t0:.0f} s")
            print(_summary("healthy, h = 0.9", rows))
            return 0
        specs = [s for s in suite_runs("full")
                 if any(stop_clearance_mm(s.as_dict(), c) < 0 for c in CORNERS)]
        variants = (False, True) if args.no_stop_damping else (False,)
        got = {v: dict(pool.map(_suite_one, [(s, v, args.calibration) for s in specs]))
               for v in variants}
    print(f"full suite: {len(specs)} runs with a corner at or past its stop, "
          f"{time.perf_counter() - t0:.0f} s")
    for v in variants:
        print("no stop damping" if v else "as drawn")
        for label, lo, hi in HEALTH_GROUPS:
            rows = [r for s in specs for c, r in zip(CORNERS, got[v][s.run_id], strict=True)
                    if r is not None and lo <= s.health[CORNERS.index(c)] < hi]
            if rows:
                print(_summary(label, rows))
    print("worn resting corners (h <= 0.75): run corner h median / lowest hw, WORN s"
          + (" | without stop damping" if args.no_stop_damping else ""))
    shifts = []
    for s in specs:
        for i, c in enumerate(CORNERS):
            r0 = got[False][s.run_id][i]
            if r0 is None:
                continue
            line = (f"  {s.run_id} {c} h {s.health[i]:.2f} {s.road_class} "
                    f"{r0['hw_median']:.3f} / {r0['hw_min']:.3f}, {r0['worn_s']} s")
            r1 = got[True][s.run_id][i] if args.no_stop_damping else None
            if r1 is not None:
                shifts.append(r0["hw_median"] - r1["hw_median"])
                line += f" | {r1['hw_median']:.3f} / {r1['hw_min']:.3f}, {r1['worn_s']} s"
            if s.health[i] <= 0.75:
                print(line)
    if shifts:
        p10, p50, p90 = np.percentile(shifts, [10, 50, 90])
        print(f"median hw as drawn - without stop damping, {len(shifts)} corners: "
              f"median {p50:+.3f}, 10-90 % {p10:+.3f} .. {p90:+.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
