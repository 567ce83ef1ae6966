"""Stepping the streaming estimator over a plant run, fed the way the ECU node feeds it."""

from __future__ import annotations

import numpy as np

from ecu.core.calibration import Calibration
from ecu.core.estimator import DamperEstimator
from plant.sim import SimResult
from tools.evaluation.ecurun import ride_inputs


def drive(r: SimResult, cal: Calibration, ride_offset_raw: int | tuple[int, ...] | None = 0,
          window_ticks: int = 0) -> tuple[DamperEstimator, np.ndarray]:
    """The estimator after every tick of `r`, and its states after every `window_ticks`
    (shape (windows, 4); none when 0). `ride_offset_raw` (per corner or all) is added to
    the ride heights, clipped to the valid raw range; None: no ride-height input."""
    body = np.stack([r.body_raw[c] for c in r.corners], 1).tolist()
    wheel = np.stack([r.wheel_raw[c] for c in r.corners], 1).tolist()
    n = len(body)
    ride = np.zeros((n, 4), dtype=np.int64)
    fresh = np.zeros((n, 4), dtype=bool)
    if ride_offset_raw is not None:
        rides = ride_inputs(r, n)
        assert rides is not None, "the run has no ride-height sensors"
        ride = np.clip(rides[0] + np.asarray(ride_offset_raw), -2047, 2046)
        fresh = rides[1]
    est = DamperEstimator(cal)
    ok = (True,) * 4
    rows = []
    rl, fl = ride.tolist(), fresh.tolist()
    for k in range(n):
        est.step(tuple(body[k]), tuple(wheel[k]), ok, tuple(rl[k]), tuple(fl[k]))
        if window_ticks and (k + 1) % window_ticks == 0:
            rows.append(list(est.state))
    return est, np.array(rows, dtype=np.int64).reshape(-1, 4)
