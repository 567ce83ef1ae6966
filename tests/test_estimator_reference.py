"""Integer estimator (ecu.core) against the independent float reference (ecu.reference)."""

from __future__ import annotations

from functools import cache

import numpy as np

from ecu.calibration_io import load_calibration
from ecu.core.estimator import DamperEstimator
from ecu.reference import FloatEstimator
from plant.scenario import Scenario
from plant.sim import run

CAL = load_calibration()
FS = 200


@cache
def _sim(road: str, kph: float, health: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    r = run(Scenario(road_class=road, speed_kph=kph, duration_s=90.0, seed=2, sensor="mems",
                     health=health, friction_n=50.0))
    return (np.stack([r.body_raw[c] for c in r.corners], 1),
            np.stack([r.wheel_raw[c] for c in r.corners], 1))


def _integer_run(body: np.ndarray, wheel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    est = DamperEstimator(CAL)
    h, ms = [], []
    for n, (b, w) in enumerate(zip(body.tolist(), wheel.tolist(), strict=True)):
        est.step(tuple(b), tuple(w), (True,) * 4)
        if (n + 1) % FS == 0:
            h.append([x / 32768 if k else np.nan for x, k in zip(est.h_ema_uq15, est.n_est,
                                                                 strict=True)])
            ms.append(list(est.ms_est_kg))
    return np.array(h), np.array(ms, float)


def test_integer_and_float_health_agree_within_0p005() -> None:
    body, wheel = _sim("C", 60.0, (0.7, 1.0, 0.9, 0.75))
    h_int, ms_int = _integer_run(body, wheel)
    ref = FloatEstimator(CAL).run(body, wheel)
    assert ref.health.shape == h_int.shape
    both = ~np.isnan(ref.health) & ~np.isnan(h_int)
    assert both[30:].all()  # every corner has estimates after 30 s
    assert np.max(np.abs(h_int[both] - ref.health[both])) < 0.005
    # the load estimate, in whole kg, agrees as well
    late = slice(30, None)
    assert np.max(np.abs(ms_int[late] - ref.load_kg[late])) <= 3


def test_agreement_holds_on_a_rough_fast_road() -> None:
    body, wheel = _sim("D", 100.0, (1.0, 0.75, 1.0, 0.7))
    h_int, _ = _integer_run(body, wheel)
    ref = FloatEstimator(CAL).run(body, wheel)
    both = ~np.isnan(ref.health) & ~np.isnan(h_int)
    assert both[30:].all()
    assert np.max(np.abs(h_int[both] - ref.health[both])) < 0.005


def test_agreement_holds_with_ride_heights() -> None:
    """The ride-height path (EMA, load, checks, rescaling both ways) in float and integer:
    a light car (fronts 510 kg, rears 430 kg), so the ride load changes the health."""
    from tools.evaluation.ecurun import ride_inputs

    r = run(Scenario(road_class="B", speed_kph=70.0, duration_s=120.0, seed=6, sensor="mems",
                     health=(0.7, 1.0, 0.9, 0.75), friction_n=80.0,
                     load_kg=(510.0, 510.0, 430.0, 430.0)))
    body = np.stack([r.body_raw[c] for c in r.corners], 1)
    wheel = np.stack([r.wheel_raw[c] for c in r.corners], 1)
    rides = ride_inputs(r, body.shape[0])
    assert rides is not None
    ride, fresh = rides
    est = DamperEstimator(CAL)
    h_int = []
    rl, fl = ride.tolist(), fresh.tolist()
    for n, (b, w) in enumerate(zip(body.tolist(), wheel.tolist(), strict=True)):
        est.step(tuple(b), tuple(w), (True,) * 4, tuple(rl[n]), tuple(fl[n]))
        if (n + 1) % FS == 0:
            h_int.append([x / 32768 if k else np.nan for x, k in zip(est.h_ema_uq15, est.n_est,
                                                                     strict=True)])
    assert all(est.ride_load_kg(c) for c in range(4))  # the ride load is in use
    plain = FloatEstimator(CAL).run(body, wheel)
    ref = FloatEstimator(CAL).run(body, wheel, None, ride, fresh)
    h = np.array(h_int)
    # from 40 s: the first solves' transient differs by up to 0.008 on this drive, with or
    # without ride heights alike; the ride load is used from about 30 s of values on
    assert not np.isnan(h[40:]).any() and not np.isnan(ref.health[40:]).any()
    assert np.max(np.abs(h[40:] - ref.health[40:])) < 0.005
    assert np.max(np.abs(ref.health[-1] - plain.health[-1])) > 0.02  # it changed h
