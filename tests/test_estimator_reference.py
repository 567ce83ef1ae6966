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
            h.append([x / 32768 if k else np.nan for x, k in zip(est.h_ema_q15, est.n_est,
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
