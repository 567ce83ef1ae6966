"""What the accelerometer noise's errors-in-variables bias costs, and removing it is worth.

    python benchmarks/noise_bias.py [--runs full-047,full-1002] [--jobs 2]
    python benchmarks/noise_bias.py --suite [--trimmed] [--no-friction] [--jobs 2]
                                                             (about 20 min on 2 cores)
    python benchmarks/noise_bias.py --second-sim [--jobs 2]  (about 8 min)

Sensor noise enters the double-integrated displacement regressor X. Least squares with
noise in a regressor is biased: the noise adds its own Gram matrix to the normal
equations, the spring coefficient shrinks, and h = Ks theta_D / theta_X reads high where
the excitation is small (docs/estimator.md, "Sensor noise"). Noise in the body sensor is
also in the heave output y, with the opposite sign to its share of X.

Noise that is independent of the motion adds, per accumulated sample, the same expected
moments E[phi_n phi_n^T] and E[phi_n y_n] to the normal equations, whatever the road. This
script computes them by passing white noise of a given in-band density (identical for the
eight sensors) through the reference's own linear chains
(`FloatEstimator.white_noise_moments`: the displacement terms, the bush lead-lag on the
linear damper term, the heave output and the pitch-coupling term; the remainder and the
friction sign, nonlinear in v_hat, and the hinge are left out). The float reference
subtracts them at every accumulation (hook `_noise_moments`). Variants:

- `ECU`: nothing subtracted, as the ECU;
- `noise removed`: the moments of the log's true noise level: the MEMS model's
  180 ug/rtHz plus the campaign's extra white noise (second simulator: its 0.03 m/s^2
  rms at 500 Hz). An oracle: the ECU does not know the extra noise;
- `datasheet noise removed` (suite only): the MEMS density alone, which a calibration can
  know from the part's data sheet;
- `noise removed, lead cancelled`: `noise removed`, and R at the lead-cancelled velocity
  of benchmarks/velocity_phase.py.

The default mode prints the median health error per corner and variant of a few suite runs
(re-simulated from their seeds), and the body sensors' noise density in 80-100 Hz, above
the MEMS anti-alias band, next to the density of the run's extra noise. `--suite` and
`--second-sim` print, per variant, the valid-estimate error (every OK / WORN second) p50 /
p95 overall and by class, and the ever-WORN counts (the float reference's states, not the
campaign's DTC metrics). `--trimmed` gives the suite's cars sensitivity-trimmed
accelerometers (plant sensor `mems-trimmed`: scale error 0, bias and noise as drawn) and
`--no-friction` no strut friction: what the remaining errors are once those are gone.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from scipy import signal

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import second_simulator  # noqa: E402  (benchmarks/, this script's directory)
from velocity_phase import (  # noqa: E402
    CORNERS,
    _campaign,
    _counts,
    _LeadCancelled,
    _plant_view,
    median_errors,
)

from dbc import ACCEL_LSB_MPS2, STANDARD_GRAVITY_MPS2, accel_sample_rate_hz  # noqa: E402
from ecu.calibration_io import load_calibration  # noqa: E402
from ecu.core.calibration import Calibration  # noqa: E402
from ecu.reference import FloatEstimator  # noqa: E402
from plant.sensor import MEMS_NOISE_DENSITY_UG_PER_RTHZ  # noqa: E402
from tests import second_sim  # noqa: E402
from tools.evaluation.campaign import select, suite_runs  # noqa: E402

HIGH_BAND_HZ = (80.0, 100.0)


def mems_density_counts() -> float:
    """The MEMS model's noise density in bus counts per sqrt(Hz) (one-sided)."""
    return MEMS_NOISE_DENSITY_UG_PER_RTHZ * 1e-6 * STANDARD_GRAVITY_MPS2 / ACCEL_LSB_MPS2


def white_density_counts(std_counts: float, rate_hz: float) -> float:
    """The one-sided density (counts per sqrt(Hz)) of white noise of `std_counts` at
    `rate_hz`."""
    return std_counts / math.sqrt(rate_hz / 2.0)


Moments = tuple[np.ndarray, np.ndarray]


def _moments(cal: Calibration, density_counts: float) -> Moments:
    """The reference's white-noise moments for sensors of `density_counts` (counts/rtHz)."""
    std = density_counts * math.sqrt(accel_sample_rate_hz() / 2.0)
    return FloatEstimator(cal).white_noise_moments(std)


class _NoiseRemoved(FloatEstimator):
    """Least squares with the given noise moments subtracted."""

    def __init__(self, cal: Calibration, moments: Moments) -> None:
        super().__init__(cal)
        self._moments = moments

    def _noise_moments(self) -> Moments | None:
        return self._moments


class _NoiseRemovedLeadCancelled(_NoiseRemoved, _LeadCancelled):
    """Both: the noise's moments subtracted and R at the lead-cancelled velocity."""


def _variants(ecu_in: Any, true_density: float,
              datasheet_density: float | None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """(health, state) per solve of the float reference, per variant."""
    body, wheel, ride = _counts(ecu_in)
    cal = load_calibration()
    true_moments = _moments(cal, true_density)  # shared by the two variants that use it
    ests: dict[str, FloatEstimator] = {"ECU": FloatEstimator(cal),
                                       "noise removed": _NoiseRemoved(cal, true_moments)}
    if datasheet_density is not None:
        ests["datasheet noise removed"] = _NoiseRemoved(cal, _moments(cal, datasheet_density))
    ests["noise removed, lead cancelled"] = _NoiseRemovedLeadCancelled(cal, true_moments)
    out = {}
    for name, est in ests.items():
        r = est.run(body, wheel, None, *ride)
        out[name] = (r.health, r.state)
    return out


def _suite_density(spec: Any) -> float:
    fs = float(accel_sample_rate_hz())
    return math.hypot(mems_density_counts(),
                      white_density_counts(spec.extra_noise_counts, fs))


def _suite_one(spec: Any) -> tuple[str, np.ndarray, dict[str, Any]]:
    view = _plant_view(spec)
    return (spec.road_class, np.asarray(spec.health, float),
            _variants(view, _suite_density(spec), mems_density_counts()))


def _second_one(run: dict[str, Any]) -> tuple[str, np.ndarray, dict[str, Any]]:
    ecu_in = second_simulator.simulate(run, ride_height=True)[2]
    density = white_density_counts(second_sim.Corner().noise_rms_mps2 / ACCEL_LSB_MPS2,
                                   float(second_sim.OUT_RATE_HZ))
    return (run["road_class"], np.array([run["health"][c] for c in CORNERS]),
            _variants(ecu_in, density, None))


def _high_band_density(counts: np.ndarray) -> float:
    """Noise density (counts per sqrt(Hz)) of a sensor's counts in HIGH_BAND_HZ (Welch)."""
    f, p = signal.welch(counts, fs=float(accel_sample_rate_hz()), nperseg=2048)
    band = (f >= HIGH_BAND_HZ[0]) & (f < HIGH_BAND_HZ[1])
    return float(np.sqrt(np.mean(p[band])))


def _run_one(spec: Any) -> tuple[Any, list[float], dict[str, list[float | None]]]:
    view = _plant_view(spec)
    body, _, _ = _counts(view)
    high = [_high_band_density(body[:, c]) for c in range(4)]
    truth = np.asarray(spec.health, float)
    out = {name: median_errors(health, state, truth) for name, (health, state)
           in _variants(view, _suite_density(spec), mems_density_counts()).items()}
    return spec, high, out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", default="full-047,full-1002", help="full-suite runs")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--suite", action="store_true", help="the whole full suite as drawn")
    ap.add_argument("--second-sim", action="store_true",
                    help="the second simulator's regular grid with ride heights")
    ap.add_argument("--trimmed", action="store_true",
                    help="suite cars with sensitivity-trimmed accelerometers")
    ap.add_argument("--no-friction", action="store_true",
                    help="suite cars without strut friction")
    args = ap.parse_args(argv)
    if args.jobs < 1:
        ap.error("--jobs must be >= 1")
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        if args.suite or args.second_sim:
            if args.suite:
                change: dict[str, Any] = {}
                if args.trimmed:
                    change["sensor"] = "mems-trimmed"
                if args.no_friction:
                    change["friction_n"] = 0.0
                print(f"full suite, {change or 'as drawn'}, float reference:")
                specs = [dataclasses.replace(s, **change) for s in suite_runs("full")]
                _campaign(list(pool.map(_suite_one, specs)))
            if args.second_sim:
                print("second simulator, regular grid, ride heights, float reference:")
                _campaign(list(pool.map(_second_one, second_simulator.runs(600.0))))
            return 0
        specs = select(suite_runs("full"), args.runs.split(","))
        if not specs:
            ap.error(f"no full-suite run among {args.runs!r}")
        fs = float(accel_sample_rate_hz())
        print(f"MEMS noise {mems_density_counts():.3f} counts/rtHz; median h error FL FR RL RR "
              "over the OK / WORN seconds")
        for spec, high, out in pool.map(_run_one, specs):
            extra = white_density_counts(spec.extra_noise_counts, fs)
            print(f"{spec.run_id} (class {spec.road_class}, {spec.speed_profile} km/h, extra "
                  f"noise {spec.extra_noise_counts:g} counts = {extra:.3f} counts/rtHz); body "
                  f"sensors at {HIGH_BAND_HZ[0]:g}-{HIGH_BAND_HZ[1]:g} Hz: "
                  + " ".join(f"{h:.3f}" for h in high) + " counts/rtHz")
            for name, row in out.items():
                print(f"  {name:30s} " + " ".join("   -  " if e is None else f"{e:+.3f}"
                                                   for e in row))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
