"""The estimator's normal equations in int32 words with per-regressor shifts.

Checked against the int32 bound itself (a worst-case period of full-scale regressors) and
against a second implementation: the same samples summed in float64 with the same
forgetting, and numpy's least squares on those sums.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ecu.calibration_io import load_calibration
from ecu.core.calibration import N_REGRESSORS, NE_DIAG_BITS, NE_SHIFT_MIN
from ecu.core.debug import check_instance
from ecu.core.estimator import N_TRI, DamperEstimator
from ecu.core.fixmath import SatCounter

CAL = load_calibration()


def _pairs() -> list[tuple[int, int]]:
    return [(i, j) for i in range(N_REGRESSORS) for j in range(i, N_REGRESSORS)]


@pytest.mark.parametrize("signs", [(1,) * N_REGRESSORS, (1, -1) * (N_REGRESSORS // 2)])
def test_a_period_of_full_scale_regressors_cannot_overflow_a_word(signs: tuple[int, ...]) -> None:
    est = DamperEstimator(CAL)
    lim = CAL.reg_limit
    top = (1 << (NE_DIAG_BITS + 1)) - 1  # the largest word _renormalise can leave
    # every word starts at that bound, with the sign the period's products will add
    est.rr_s32[0] = [signs[i] * signs[j] * top for i, j in _pairs()]
    est.ry_s32[0] = [s * top for s in signs]
    phi = [s * lim for s in signs]
    for _ in range(CAL.solve_period_ticks):
        est._accumulate(0, phi, lim)
    grown = top + CAL.solve_period_ticks * ((lim * lim) >> (2 * NE_SHIFT_MIN))
    words = est.rr_s32[0] + est.ry_s32[0]
    assert min(abs(v) for v in words) >= grown  # every word did grow by the whole period
    assert max(abs(v) for v in words) < 1 << 31
    check_instance(est)  # and the debug walk agrees: every _s32 word fits


def test_calibration_rejects_a_regressor_limit_that_could_overflow() -> None:
    with pytest.raises(ValueError, match="reg_limit"):
        dataclasses.replace(CAL, reg_limit=CAL.reg_limit * 2 + 1)


class _FloatSums:
    """The second implementation: the same sums in float64, with the same forgetting."""

    def __init__(self) -> None:
        self.rf = np.zeros((N_REGRESSORS, N_REGRESSORS))
        self.yf = np.zeros(N_REGRESSORS)
        self.yy = 0.0


_BASE = np.array([2.0 ** 16, 2.0 ** 14, 2.0 ** 18, 2.0 ** 13, 2.0 ** 15, 2.0 ** 14,
                  2.0 ** 17, 2.0 ** 13, 2.0 ** 19, 0.0])


def _drive(est: DamperEstimator, ref: _FloatSums, periods: list[float],
           rng: np.random.Generator) -> None:
    """Accumulate periods of correlated regressors (regressor rms about `_BASE` times the
    period's factor; the last one silent) into axle 0 of `est` and into `ref`."""
    mix = np.eye(N_REGRESSORS) + 0.6 * rng.standard_normal((N_REGRESSORS, N_REGRESSORS))
    mix /= np.sqrt((mix ** 2).sum(1, keepdims=True))
    theta = rng.standard_normal(N_REGRESSORS) * 2.0 ** -2
    lam = 1.0 - 2.0 ** -CAL.forget_shift
    lim = CAL.reg_limit
    for amp in periods:
        for _ in range(CAL.solve_period_ticks):
            z = mix @ rng.standard_normal(N_REGRESSORS)
            phi = np.clip(np.rint(amp * _BASE * z), -lim, lim)
            y = float(np.clip(np.rint(phi @ theta + amp * 2.0 ** 12 * rng.standard_normal()),
                              -lim, lim))
            est._accumulate(0, [int(v) for v in phi], int(y))
            ref.rf += np.outer(phi, phi)
            ref.yf += phi * y
            ref.yy += y * y
        est._forget(0)
        ref.rf *= lam
        ref.yf *= lam
        ref.yy *= lam


def _unscaled(est: DamperEstimator) -> tuple[np.ndarray, np.ndarray]:
    rs = est.rs_u8[0]
    r = np.zeros((N_REGRESSORS, N_REGRESSORS))
    for t, (i, j) in enumerate(_pairs()):
        r[i, j] = r[j, i] = est.rr_s32[0][t] * 2.0 ** (rs[i] + rs[j])
    y = np.array([est.ry_s32[0][i] * 2.0 ** (rs[i] + est.ys_u8[0])
                  for i in range(N_REGRESSORS)])
    return r, y


def test_scaled_words_hold_the_sums_through_rising_and_falling_excitation() -> None:
    rng = np.random.default_rng(7)
    est = DamperEstimator(CAL)
    ref = _FloatSums()
    # regressor rms 2**12 .. 2**18 (the least excited corners of the campaign hold about
    # 2**13), then a 16x rougher road (shifts must grow), then the quiet road again for
    # five memories (they fall back). Resolution: at the floor a word's unit is a product
    # of 2**20, so a regressor of rms 2**12 is held to about 1e-3; off the floor the unit
    # follows the diagonal (2**-26 of it per product).
    shifts = []
    for periods, tol in (([0.5] * 60, 1.5e-3), ([8.0] * 30, 2e-5), ([0.5] * 320, 1.5e-3)):
        _drive(est, ref, periods, rng)
        shifts.append(list(est.rs_u8[0]))
        r, y = _unscaled(est)
        scale = np.sqrt(np.outer(np.diag(ref.rf), np.diag(ref.rf)))
        live = scale > 0
        assert np.all(np.abs(r - ref.rf)[live] <= tol * scale[live])
        assert np.all(np.abs(y - ref.yf) <= tol * np.sqrt(np.diag(ref.rf) * ref.yy))
        # the silent regressor's row and column stay exactly zero
        assert all(est.rr_s32[0][t] == 0 for t, (i, j) in enumerate(_pairs()) if j == 9)
        assert max(est.rr_s32[0]) < 1 << (NE_DIAG_BITS + 1)
        assert min(est.rs_u8[0]) >= NE_SHIFT_MIN and len(est.rr_s32[0]) == N_TRI
    # the rough road moved the shifts up, five memories of the quiet road brought them back
    # (within one bit: the first quiet stretch was a memory long, its sums still growing)
    assert sum(b > a for a, b in zip(shifts[0], shifts[1], strict=True)) >= 6
    assert max(shifts[1]) >= NE_SHIFT_MIN + 4
    assert all(abs(c - a) <= 1 for a, c in zip(shifts[0], shifts[2], strict=True))


def test_solution_of_the_scaled_equations_matches_float_least_squares() -> None:
    rng = np.random.default_rng(11)
    est = DamperEstimator(CAL)
    ref = _FloatSums()
    _drive(est, ref, [0.5] * 40 + [4.0] * 20, rng)
    rf, yf = ref.rf, ref.yf
    th, e, e_r = est._theta(0, SatCounter())
    got = np.array([th[i] * 2.0 ** (e_r - e[i] - 30) for i in range(9)])
    want = np.linalg.solve(rf[:9, :9], yf[:9])
    assert np.abs(got - want).max() <= 3e-3 * np.abs(want).max()
