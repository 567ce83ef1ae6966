"""The integer velocity estimate against its analytic transfer function.

v_hat is a DC blocker on the relative acceleration and a leaky trapezoidal integrator, both
with the pole p = 2**-vel_shift_final per tick once the gear shift is over: against the true
velocity it is the double high-pass s^2 / (s + p)^2, which leads by 2 atan(p / w) with a gain
of w^2 / (w^2 + p^2). The damper remainder R(v) is evaluated at this estimate, and its lead is
the class-dependent bias of docs/estimator.md, "The remainder's velocity phase".
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ecu.calibration_io import load_calibration
from ecu.core.estimator import DamperEstimator

CAL = load_calibration()
FS_HZ = 200
REST_COUNTS = 2048  # 1 g on both sensors: zero relative acceleration
AMPLITUDE_COUNTS = 200  # ~1 m/s^2 of relative acceleration


def _phasor_ratio(freq_hz: float) -> complex:
    """v_hat / v_true as a complex ratio, from a relative-acceleration sine at freq_hz."""
    w_per_tick = 2.0 * math.pi * freq_hz / FS_HZ
    n = int(60.0 * FS_HZ)
    est = DamperEstimator(CAL)
    v_hat = np.empty(n)
    body = (REST_COUNTS,) * 4
    for k in range(n):
        wheel_counts = REST_COUNTS + round(AMPLITUDE_COUNTS * math.sin(w_per_tick * k))
        est.step(body, (wheel_counts,) * 4, (True,) * 4)
        v_hat[k] = est.vhat_q8v[0]
    k = np.arange(n)[n // 2:]  # long after the gear shift (4 s) and its transient
    basis = np.stack([np.sin(w_per_tick * k), np.cos(w_per_tick * k), np.ones(k.size)], 1)
    c_sin, c_cos, _ = np.linalg.lstsq(basis, v_hat[n // 2:], rcond=None)[0]
    # a = A sin(wk) (phasor -jA, in Q8c = counts * 2**in_shift); v_true = a / (j w) per tick
    a_phasor = -1j * AMPLITUDE_COUNTS * 2 ** CAL.in_shift
    return complex(c_cos, -c_sin) / (a_phasor / (1j * w_per_tick))


@pytest.mark.parametrize("freq_hz", [0.3, 1.0, 3.0])
def test_the_velocity_estimate_is_a_double_high_pass_of_the_true_velocity(
        freq_hz: float) -> None:
    p = 2.0 ** -CAL.vel_shift_final * FS_HZ  # rad/s
    w = 2.0 * math.pi * freq_hz
    ratio = _phasor_ratio(freq_hz)
    lead_deg = math.degrees(math.atan2(ratio.imag, ratio.real))
    assert lead_deg == pytest.approx(math.degrees(2.0 * math.atan(p / w)), abs=0.3)
    assert abs(ratio) == pytest.approx(w * w / (w * w + p * p), rel=0.01)
