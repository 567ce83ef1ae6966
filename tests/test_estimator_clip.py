"""Sensor clipping at any range: the flat top of a saturated part means ROAD_TOO_ROUGH.

A part clipped at its full scale repeats its full-scale code (an 8 g part reads 16383 or
-16384 counts of 1/2048 g, far below the 16 g rule |counts| >= 32000); live signals with
noise do not repeat exactly at several g."""

from __future__ import annotations

import numpy as np

from ecu.calibration_io import load_calibration
from ecu.core.estimator import ROAD_TOO_ROUGH, DamperEstimator

REST = 2048  # +1 g at rest


def _after(wheel_tail: list[int], ok_tail: bool = True) -> DamperEstimator:
    """13 s of quiet driving (noise), then `wheel_tail` on every wheel sensor."""
    rng = np.random.default_rng(3)
    est = DamperEstimator(load_calibration())
    n = 13 * 200
    body = np.round(REST + rng.normal(0.0, 30.0, n)).astype(int)
    wheel = np.round(REST + rng.normal(0.0, 300.0, n)).astype(int)
    for k in range(n):
        est.step((int(body[k]),) * 4, (int(wheel[k]),) * 4, (True,) * 4)
    for w in wheel_tail:
        est.step((REST,) * 4, (w,) * 4, (ok_tail,) * 4)
    return est


def test_two_equal_samples_at_8g_full_scale_are_a_clip() -> None:
    for code in (16383, -16384, 8191, -8192):  # an 8 g part up and down, a 4 g part
        est = _after([9000, code, code])
        assert est.rough_hold[0] > 0 and est.state[0] == ROAD_TOO_ROUGH, code


def test_no_clip_without_an_exact_repeat_or_below_4g_or_on_a_held_sample() -> None:
    for tail, ok in (([16383, 16380], True), ([5000, 5000], True), ([16383, 16383], False)):
        est = _after(tail, ok)
        assert est.rough_hold[0] == 0 and est.state[0] != ROAD_TOO_ROUGH, tail
