"""How much of the health error the campaign's extra sensor errors cause.

    python benchmarks/sensor_error_budget.py [--suite full] [--runs full-047,full-068,...]

Each run of an evaluation suite is simulated three times from its seed: as the campaign
draws it, without its extra accelerometer noise (`extra_noise_counts` = 0), and without its
extra offset (`extra_bias_counts` = 0); the plant's MEMS model (noise density, bias, scale,
range, quantisation) stays in every case. The float reference of the estimator
(`ecu.reference.FloatEstimator`, equal to the integer ECU within 0.005) reads each log, and
the script prints its final health and load estimates per corner next to the truth.

Noise on the accelerometers enters the double-integrated displacement regressor, and least
squares with noise in a regressor is biased (errors in variables): the spring coefficient
shrinks, so h and the load estimate read high, most where the excitation is small.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ecu.reference import FloatEstimator  # noqa: E402
from plant.batch import run_batch  # noqa: E402
from tools.evaluation.campaign import ecu_view, suite_runs  # noqa: E402
from tools.evaluation.ecurun import _counts, load_calibration  # noqa: E402

DEFAULT_RUNS = "full-047,full-068,full-101,full-103"
CASES: tuple[tuple[str, dict[str, Any]], ...] = (
    ("as drawn", {}), ("no extra noise", {"extra_noise_counts": 0.0}),
    ("no extra offset", {"extra_bias_counts": 0.0}))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--suite", default="full")
    ap.add_argument("--runs", default=DEFAULT_RUNS, help="comma-separated run ids")
    args = ap.parse_args(argv)
    specs = {s.run_id: s for s in suite_runs(args.suite)}
    cal = load_calibration()
    for rid in args.runs.split(","):
        if rid not in specs:
            print(f"unknown run {rid!r} in suite {args.suite!r}", file=sys.stderr)
            return 2
        s = specs[rid]
        print(f"{rid}: road {s.road_class}, speed {s.speed_profile}, range {s.range_g:g} g, "
              f"extra noise {s.extra_noise_counts:g} counts rms, extra offset "
              f"{s.extra_bias_counts:g} counts, true health {s.health}")
        for label, change in CASES:
            spec = dataclasses.replace(s, **change)
            view = ecu_view(spec, run_batch([spec.scenario()], workers=1)[0])
            body = np.asarray(_counts(view, "body_raw")).T
            wheel = np.asarray(_counts(view, "wheel_raw")).T
            res = FloatEstimator(cal).run(body, wheel)
            h = " ".join(f"{x:.3f}" for x in res.health[-1])
            load = " ".join(f"{x:.0f}" for x in res.load_kg[-1])
            print(f"  {label:16s} h {h}   load estimate (kg) {load}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
