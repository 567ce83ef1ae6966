"""The float reference's white-noise moments (what sensor noise adds to the normal
equations, benchmarks/noise_bias.py) against the same moments computed a second way: from
the impulse responses of the chains, E[u v] = sigma^2 sum_k h_u[k] h_v[k] for white input."""

from __future__ import annotations

import numpy as np
import pytest

from ecu.calibration_io import load_calibration
from ecu.reference import FloatEstimator

STD_COUNTS = 3.0
IMPULSE_SAMPLES = 16_384  # the chains' responses have decayed to nothing by then
# Monte Carlo record of 3000 s: over seeds 0-3 the moments came within 4.1 % of the
# impulse-response values, and D y within 0.9 % of the X y scale
N_SAMPLES = 600_000
REL_TOL = 0.08
CROSS_TOL = 0.02


@pytest.fixture(scope="module")
def moments() -> tuple[FloatEstimator, tuple[np.ndarray, np.ndarray]]:
    est = FloatEstimator(load_calibration())
    return est, est.white_noise_moments(STD_COUNTS, n_samples=N_SAMPLES)


def _impulse_responses(est: FloatEstimator) -> dict[str, np.ndarray]:
    """Responses of spring, damper (linear part, through the bush) and heave terms to a unit
    count on one sensor (wheel for the corner's terms, and the heave's own body sensor)."""
    cal = est.cal
    unit = np.zeros(IMPULSE_SAMPLES)
    unit[0] = 1.0
    ins = 2.0 ** cal.in_shift
    _, x_spring, v_linear, _ = est._displacement_terms(unit * ins)
    return {"X": x_spring * 2.0 ** -cal.reg_shift_x,
            "D": est._bush(v_linear) * 2.0 ** -cal.reg_shift_d,
            "y": est._band(unit * ins * 0.5)}


def test_spring_and_damper_variances_match_the_impulse_responses(moments) -> None:
    est, (pp, _) = moments
    h = _impulse_responses(est)
    var = STD_COUNTS ** 2
    # a_rel = wheel - body: two independent sensors of the same noise
    expected = {(0, 0): 2 * var * h["X"] @ h["X"], (2, 2): 2 * var * h["D"] @ h["D"],
                (0, 2): 2 * var * h["X"] @ h["D"]}
    for ax in (0, 1):
        for (i, j), e in expected.items():
            for side in (0, 1):
                got = pp[ax, i + side, j + side]
                assert got == pytest.approx(e, rel=REL_TOL), (ax, i + side, j + side)


def test_body_noise_in_the_heave_is_anticorrelated_with_its_corner_terms(moments) -> None:
    """y holds +body / 2, X holds -body: E[X y] = -sigma^2 sum h_X h_y per corner, h_y the
    heave's response to one of its body sensors (the 1/2 included)."""
    est, (pp, py) = moments
    h = _impulse_responses(est)
    var = STD_COUNTS ** 2
    for ax in (0, 1):
        for side in (0, 1):
            assert py[ax, side] == pytest.approx(-var * h["X"] @ h["y"], rel=REL_TOL)
            # D y is about 7.5 % of X y (the bush lag), so it gets an absolute tolerance
            assert py[ax, 2 + side] == pytest.approx(-var * h["D"] @ h["y"],
                                                     abs=CROSS_TOL * abs(py[ax, side]))


def test_independent_corners_do_not_correlate(moments) -> None:
    _, (pp, _) = moments
    for ax in (0, 1):
        scale = np.sqrt(pp[ax, 0, 0] * pp[ax, 1, 1])
        assert abs(pp[ax, 0, 1]) < 0.05 * scale
        # no noise in the friction and hinge regressors
        assert not pp[ax, 4:6].any() and not pp[ax, 9].any()
