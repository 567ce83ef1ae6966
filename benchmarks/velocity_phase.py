"""What the velocity estimate's phase costs the damper remainder, road class by road class.

    python benchmarks/velocity_phase.py [--run full-1002] [--classes ABCD] [--friction-n 0]
                                        [--topmount] [--trimmed] [--jobs 2]
    python benchmarks/velocity_phase.py --suite [--jobs 2]       (about 10 min on 2 cores)
    python benchmarks/velocity_phase.py --second-sim [--jobs 2]  (about 5 min)

The damper regressor takes its linear part exactly from the band-passed displacement chain,
and only the remainder R(v) = F_nom(v) / c0 - v of the nominal curve from the separately
integrated velocity estimate: v_hat = s^2 / (s + p)^2 * a_rel / s, a double high-pass with
p = 2**-9 per tick (0.062 Hz) after the gear shift. Its phase lead 2 atan(p / w), 7 degrees
at 1 Hz, turns part of R into a spring-like term. R's share of the damper force and its sign
change with the velocity amplitude (the curve is steeper than c0 below 0.05 m/s in rebound,
flatter above), so the error it causes depends on the road class.

One suite run (re-simulated from its seed) is driven on each class, by default as a nominal
car: no potholes, no strut friction, a rigid top mount, the run's MEMS sensors and no extra
noise (`--trimmed`: the same sensors with their sensitivities trimmed, scale error 0).
The float reference (`ecu.reference.FloatEstimator`) runs it three ways:

- `ECU`: R at v_hat, as the ECU does;
- `lead cancelled`: R at v_hat + 2 p J, J = v_hat integrated with the leak p: the first-order
  phase lead cancelled (a shift and an add per sample in integers);
- `true velocity`: R at the plant's true damper velocity passed through a 6th-order 40 Hz
  Butterworth low-pass (the sensors' anti-alias filter, approximately): an oracle.

The friction sign keeps v_hat in all three. Prints, per class and variant, the median
health error (h - truth) of each corner over its OK / WORN seconds after the first 60 s.

`--suite` runs every full-suite run as drawn (friction, bush, noise, ride heights) and
`--second-sim` the second simulator's regular grid with ride heights
(benchmarks/second_simulator.py), each with `ECU` and `lead cancelled` only, and print the
valid-estimate error (every OK / WORN second) p50 / p95 overall and p95 per class, the
h <= 0.75 corners ever WORN and the h >= 0.9 corners ever WORN (every road class). These
are the float reference's states, not the campaign's DTC metrics.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from scipy import signal

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import second_simulator  # noqa: E402  (benchmarks/, this script's directory)

from dbc import ACCEL_LSB_MPS2, accel_sample_rate_hz  # noqa: E402
from ecu.calibration_io import load_calibration  # noqa: E402
from ecu.core.calibration import Calibration  # noqa: E402
from ecu.reference import OK, WORN, FloatEstimator  # noqa: E402
from tools.evaluation.campaign import ecu_view, select, suite_runs  # noqa: E402
from tools.evaluation.ecurun import ride_inputs  # noqa: E402

CORNERS = ("fl", "fr", "rl", "rr")
VARIANTS = ("ECU", "lead cancelled", "true velocity")
VALID_STATES = (OK, WORN)
SKIP_S = 60.0


class _LeadCancelled(FloatEstimator):
    """R at v_hat + 2 p J (the double high-pass's first-order phase lead cancelled)."""

    def _remainder_velocity(self, v_hat_q8v: np.ndarray, corner: int) -> np.ndarray:
        cal = self.cal
        out = np.empty_like(v_hat_q8v)
        vk = cal.vel_shift_start
        j = 0.0
        for i, v in enumerate(v_hat_q8v):
            if vk < cal.vel_shift_final and (i + 1) % cal.vel_gear_ticks == 0:
                vk += 1
            p = 2.0 ** -vk
            j = j * (1.0 - p) + v
            out[i] = v + 2.0 * p * j
        return out


class _TrueVelocity(FloatEstimator):
    """R at the plant's damper velocity (compression +), low-passed like the sensors."""

    def __init__(self, cal: Calibration, velocity_mps: np.ndarray) -> None:
        super().__init__(cal)
        q8v_per_mps = 2.0 ** cal.in_shift * accel_sample_rate_hz() / ACCEL_LSB_MPS2
        b, a = signal.butter(6, 40.0, fs=float(accel_sample_rate_hz()))
        self._v_q8v = signal.lfilter(b, a, velocity_mps, axis=0) * q8v_per_mps

    def _remainder_velocity(self, v_hat_q8v: np.ndarray, corner: int) -> np.ndarray:
        return self._v_q8v[: v_hat_q8v.size, corner]


def _counts(ecu_in: Any) -> tuple[np.ndarray, np.ndarray, Any]:
    """(body, wheel) counts as (n, 4) floats and the ride-height inputs (None, None
    without) of anything with the SimResult raw fields."""
    body = np.stack([np.asarray(ecu_in.body_raw[c]) for c in CORNERS], 1).astype(float)
    wheel = np.stack([np.asarray(ecu_in.wheel_raw[c]) for c in CORNERS], 1).astype(float)
    return body, wheel, ride_inputs(ecu_in, body.shape[0]) or (None, None)


def _plant_view(spec: Any) -> Any:
    """The ECU's view of a suite run, simulated from its seed."""
    from plant.batch import run_batch

    return ecu_view(spec, run_batch([spec.scenario()], workers=1)[0])


def _one(job: tuple[Any, str]) -> tuple[str, dict[str, list[float | None]]]:
    spec, road_class = job
    spec = dataclasses.replace(spec, road_class=road_class)
    view = _plant_view(spec)
    body, wheel, ride = _counts(view)
    n = body.shape[0]
    # the plant's damper velocity is + in extension; v_hat integrates wheel - body (+ up)
    v_true = -np.stack([view.truth[f"damper_velocity_{c}_mps"][:n] for c in CORNERS], 1)
    cal = load_calibration()
    estimators = {"ECU": FloatEstimator(cal), "lead cancelled": _LeadCancelled(cal),
                  "true velocity": _TrueVelocity(cal, v_true)}
    truth = np.asarray(spec.health, float)
    out: dict[str, list[float | None]] = {}
    for name, est in estimators.items():
        r = est.run(body, wheel, None, *ride)
        late = r.tick / accel_sample_rate_hz() > SKIP_S
        out[name] = median_errors(r.health, r.state, truth, late)
    return road_class, out


def median_errors(health: np.ndarray, state: np.ndarray, truth: np.ndarray,
                  keep: np.ndarray | None = None) -> list[float | None]:
    """Per corner the median of health - truth over the OK / WORN solves (and `keep`, a
    per-solve mask, if given); None where there is none."""
    row: list[float | None] = []
    for c in range(len(CORNERS)):
        sel = np.isin(state[:, c], VALID_STATES)
        if keep is not None:
            sel &= keep
        row.append(float(np.median(health[sel, c] - truth[c])) if sel.any() else None)
    return row


def _two_ways(ecu_in: Any) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """(health, state) per solve of the float reference, as the ECU and lead cancelled."""
    body, wheel, ride = _counts(ecu_in)
    cal = load_calibration()
    out = {}
    for name, est in (("ECU", FloatEstimator(cal)), ("lead cancelled", _LeadCancelled(cal))):
        r = est.run(body, wheel, None, *ride)
        out[name] = (r.health, r.state)
    return out


def _suite_one(spec: Any) -> tuple[str, np.ndarray, dict[str, Any]]:
    return spec.road_class, np.asarray(spec.health, float), _two_ways(_plant_view(spec))


def _second_one(run: dict[str, Any]) -> tuple[str, np.ndarray, dict[str, Any]]:
    ecu_in = second_simulator.simulate(run, ride_height=True)[2]
    return run["road_class"], np.array([run["health"][c] for c in CORNERS]), _two_ways(ecu_in)


def _campaign(results: list[tuple[str, np.ndarray, dict[str, Any]]]) -> None:
    """Print the valid-error p50 / p95 (overall and by class) and the ever-WORN counts of
    each variant in `results` (road class, true health per corner, {variant: (health,
    state)} per run)."""
    for name in results[0][2]:
        err: list[np.ndarray] = []
        by_class: dict[str, list[np.ndarray]] = {}
        worn_found = worn_total = healthy_worn = 0
        for road_class, truth, out in results:
            health, state = out[name]
            for c in range(len(CORNERS)):
                e = np.abs(health[np.isin(state[:, c], VALID_STATES), c] - truth[c])
                err.append(e)
                by_class.setdefault(road_class, []).append(e)
                ever_worn = bool(np.any(state[:, c] == WORN))
                if truth[c] <= 0.75:
                    worn_total += 1
                    worn_found += ever_worn
                healthy_worn += ever_worn and truth[c] >= 0.9
        e_all = np.concatenate(err)
        cls = " ".join(f"{k} {np.percentile(np.concatenate(v), 95):.3f}"
                       for k, v in sorted(by_class.items()) if np.concatenate(v).size)
        print(f"  {name:15s} {e_all.size} valid s, p50 {np.median(e_all):.4f} p95 "
              f"{np.percentile(e_all, 95):.4f} (by class {cls}); h <= 0.75 ever WORN "
              f"{worn_found}/{worn_total}; h >= 0.9 ever WORN {healthy_worn}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", default="full-1002", help="full-suite run to re-simulate")
    ap.add_argument("--classes", default="ABCD", help="road classes to drive it on")
    ap.add_argument("--friction-n", type=float, default=0.0, help="strut friction (N)")
    ap.add_argument("--topmount", action="store_true", help="keep the top-mount bush")
    ap.add_argument("--trimmed", action="store_true",
                    help="sensitivity-trimmed accelerometers (plant sensor mems-trimmed)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--suite", action="store_true", help="the whole full suite as drawn")
    ap.add_argument("--second-sim", action="store_true",
                    help="the second simulator's regular grid with ride heights")
    args = ap.parse_args(argv)
    if args.suite or args.second_sim:
        with ProcessPoolExecutor(max_workers=max(args.jobs, 1)) as pool:
            if args.suite:
                print("full suite as drawn, float reference:")
                _campaign(list(pool.map(_suite_one, suite_runs("full"))))
            if args.second_sim:
                print("second simulator, regular grid, ride heights, float reference:")
                _campaign(list(pool.map(_second_one, second_simulator.runs(600.0))))
        return 0
    specs = select(suite_runs("full"), [args.run])
    if not specs or args.jobs < 1 or not args.classes:
        print(f"no run {args.run!r} in the full suite" if not specs else
              "--jobs must be >= 1 and --classes non-empty", file=sys.stderr)
        return 2
    spec = dataclasses.replace(specs[0], potholes=(), friction_n=args.friction_n,
                               topmount=args.topmount, extra_noise_counts=0.0,
                               sensor="mems-trimmed" if args.trimmed else specs[0].sensor)
    print(f"{args.run} re-simulated, friction {args.friction_n:g} N, "
          f"{'top-mount bush' if args.topmount else 'rigid top mount'}, "
          f"{'trimmed sensors, ' if args.trimmed else ''}no extra noise; "
          f"health {dict(zip(CORNERS, spec.health, strict=True))}")
    print("median h error per corner (FL FR RL RR), OK / WORN after 60 s")
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        for road_class, out in pool.map(_one, [(spec, c) for c in args.classes.upper()]):
            for name in VARIANTS:
                cells = " ".join("   -  " if e is None else f"{e:+.3f}" for e in out[name])
                print(f"  class {road_class}  {name:15s} {cells}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
