"""Stepping the streaming estimator over a plant run, fed the way the ECU node feeds it."""

from __future__ import annotations

from typing import Any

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


def ecu_inputs(r: Any) -> np.ndarray:
    """The ECU's input of a run (a SimResult or an `ecu_view` of one), (n, 20) int64: body
    and wheel counts, sample_ok (1), ride heights and ride_fresh (zeros without sensors)."""
    body = np.stack([r.body_raw[c] for c in r.corners], 1)
    wheel = np.stack([r.wheel_raw[c] for c in r.corners], 1)
    n = body.shape[0]
    rides = ride_inputs(r, n)
    ride, fresh = (np.zeros((n, 4), np.int64), np.zeros((n, 4), bool)) if rides is None \
        else (np.asarray(rides[0]), np.asarray(rides[1]))
    return np.hstack([body, wheel, np.ones((n, 4), np.int64), ride,
                      fresh.astype(np.int64)]).astype(np.int64)


def campaign_inputs(run_id: str, duration_s: float) -> np.ndarray:
    """`ecu_inputs` of the first `duration_s` of full-suite run `run_id`, as the campaign's
    ECU sees it (start offset and extra sensor errors applied)."""
    import dataclasses

    from plant.batch import run_batch
    from tools.evaluation.campaign import ecu_view, select, suite_runs

    spec = dataclasses.replace(select(suite_runs("full"), [run_id])[0], duration_s=duration_s)
    return ecu_inputs(ecu_view(spec, run_batch([spec.scenario()], workers=1)[0]))
