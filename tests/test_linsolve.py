"""The integer normal-equation solver against numpy least squares (independent)."""

from __future__ import annotations

import numpy as np

from ecu.core.fixmath import SatCounter
from ecu.core.linsolve import ratio_q16, solve_normal_q30


def _normal(p: np.ndarray, y: np.ndarray) -> tuple[list[int], list[int]]:
    po = p.astype(object)
    r = po.T @ po
    n = p.shape[1]
    upper = [int(r[i, j]) for i in range(n) for j in range(i, n)]
    return upper, [int(v) for v in po.T @ y.astype(object)]


def test_solution_matches_lstsq_on_badly_scaled_correlated_regressors() -> None:
    rng = np.random.default_rng(7)
    n = 10
    p = rng.standard_normal((4000, n)) * 2.0 ** rng.integers(6, 20, n)
    p[:, 3] += 0.9 * p[:, 2]
    p = np.round(p).astype(np.int64)
    y = np.round(p @ rng.standard_normal(n) + rng.standard_normal(4000) * 50).astype(np.int64)
    rr, ry = _normal(p, y)
    sat = SatCounter()
    th, e, e_r = solve_normal_q30(rr, ry, n, 1 << 4, sat)
    got = np.array([t * 2.0 ** (e_r - ei - 30) for t, ei in zip(th, e, strict=False)])
    ref = np.linalg.lstsq(p.astype(float), y.astype(float), rcond=None)[0]
    assert np.max(np.abs(got - ref) / np.abs(ref)) < 1e-5
    assert sat.count == 0
    q = ratio_q16(th[2], th[0], e[0] - e[2], sat)
    assert abs(q / 65536 - ref[2] / ref[0]) < 1e-4


def test_unexcited_regressor_gives_zero_not_noise() -> None:
    rng = np.random.default_rng(1)
    p = np.round(rng.standard_normal((500, 3)) * 1000).astype(np.int64)
    p[:, 2] = 0
    y = 3 * p[:, 0] - 2 * p[:, 1]
    rr, ry = _normal(p, y)
    th, e, e_r = solve_normal_q30(rr, ry, 3, 1 << 10, SatCounter())
    assert th[2] == 0
    assert abs(th[0] * 2.0 ** (e_r - e[0] - 30) - 3) < 1e-3
