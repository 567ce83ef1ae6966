"""c/shockbench_linsolve.h against ecu/core/linsolve.solve_normal_q30 and the batch kernel's
mirror: the same solution, exponents and saturation count, in int64 arithmetic only
(compiled with -fsanitize=undefined, so any signed overflow fails the run), on the full
suite's ill-conditioned solves (tests/fixtures/ill_conditioned_solves.json) and on random
systems from well-conditioned to singular and indefinite."""

from __future__ import annotations

import json
import random
from pathlib import Path

import numpy as np

from ecu.core.fixmath import SatCounter
from ecu.core.linsolve import solve_normal_q30
from tests.c_build import REPO, build_driver, needs_cc, run_driver

pytestmark = needs_cc

DRIVER = r"""
#include <inttypes.h>
#include <stdio.h>
#include "shockbench_linsolve.h"

int main(void) {
    int n, i, e[SB_SOLVE_MAX_N], e_r;
    int64_t ridge, r[SB_SOLVE_MAX_N * (SB_SOLVE_MAX_N + 1) / 2], rhs[SB_SOLVE_MAX_N];
    int64_t th[SB_SOLVE_MAX_N];
    while (scanf("%d %" SCNd64, &n, &ridge) == 2) {
        uint8_t sat = 0;
        if (n < 1 || n > SB_SOLVE_MAX_N) return 2;
        for (i = 0; i < n * (n + 1) / 2; i++) if (scanf("%" SCNd64, &r[i]) != 1) return 2;
        for (i = 0; i < n; i++) if (scanf("%" SCNd64, &rhs[i]) != 1) return 2;
        e_r = sb_solve_normal_q30(r, rhs, n, ridge, th, e, &sat);
        for (i = 0; i < n; i++) printf("%" PRId64 " ", th[i]);
        for (i = 0; i < n; i++) printf("%d ", e[i]);
        printf("%d %u\n", e_r, sat);
    }
    return 0;
}
"""
FIXTURE = REPO / "tests" / "fixtures" / "ill_conditioned_solves.json"
RIDGE_Q30 = 1 << 10


def _upper(m: list[list[int]]) -> list[int]:
    n = len(m)
    return [m[i][j] for i in range(n) for j in range(i, n)]


def random_systems(rng: random.Random) -> list[tuple[list[int], list[int], int, int]]:
    """Gram matrices of random regressors (n = 10, as the estimator's axle) at scales from
    2**0 to 2**30 per regressor, some regressors collinear or silent, scaled to the
    estimator's int32 words; then symmetric indefinite and int64-sized ones."""
    out = []
    for case in range(150):
        n = 10
        samples = rng.randint(3, 40)
        phi = np.array([[rng.gauss(0, 1) for _ in range(n)] for _ in range(samples)])
        scale = np.array([2.0 ** rng.uniform(0, 30) for _ in range(n)])
        phi *= scale
        if case % 3 == 0:
            phi[:, rng.randrange(n)] = phi[:, rng.randrange(n)] * rng.choice((1, -1, 0.5))
        if case % 5 == 0:
            phi[:, rng.randrange(n)] = 0.0
        gram = phi.T @ phi
        y = phi @ np.array([rng.gauss(0, 1) for _ in range(n)]) + rng.gauss(0, 1)
        rhs = phi.T @ y
        top = max(float(np.max(np.abs(gram))), 1.0)
        k = 2.0 ** (26 - np.ceil(np.log2(top)))
        m = [[int(round(gram[i, j] * k)) for j in range(n)] for i in range(n)]
        b = [int(round(v * k)) for v in rhs]
        b = [max(-(2**31), min(2**31 - 1, v)) for v in b]
        out.append((_upper(m), b, n, RIDGE_Q30))
    for _ in range(60):  # indefinite, every size, words up to int64
        n = rng.randint(1, 10)
        bits = rng.choice((8, 31, 40, 62))
        m = [[0] * n for _ in range(n)]
        for i in range(n):
            for j in range(i, n):
                m[i][j] = m[j][i] = rng.randint(-(2**bits), 2**bits)
        out.append((_upper(m), [rng.randint(-(2**bits), 2**bits) for _ in range(n)], n,
                    rng.choice((0, 1, RIDGE_Q30, 1 << 20))))
    return out


def _cases() -> list[tuple[list[int], list[int], int, int]]:
    doc = json.loads(FIXTURE.read_text())
    fixed = [(s["r_upper"], s["rhs"], s["n"], s["ridge_q30"]) for s in doc["solves"]]
    return fixed + random_systems(random.Random(22))


def _python(r: list[int], rhs: list[int], n: int, ridge: int) -> tuple[list[int], int]:
    sat = SatCounter()
    th, e, e_r = solve_normal_q30(list(r), list(rhs), n, ridge, sat)
    return [*th, *e, e_r], sat.count


def test_c_solve_equals_python_in_int64(tmp_path: Path) -> None:
    binary = build_driver(DRIVER, tmp_path, "solve")
    cases = _cases()
    stdin = "".join(f"{n} {ridge} {' '.join(map(str, r))} {' '.join(map(str, b))}\n"
                    for r, b, n, ridge in cases)
    lines = run_driver(binary, stdin)
    assert len(lines) == len(cases)
    saturating = 0
    for index, ((r, b, n, ridge), line) in enumerate(zip(cases, lines, strict=True)):
        *values, count = (int(v) for v in line.split())
        want, want_count = _python(r, b, n, ridge)
        assert (values, count) == (want, want_count), f"case {index}"
        saturating += want_count > 0
    n_fixed = len(json.loads(FIXTURE.read_text())["solves"])
    assert all(_python(r, b, n, ridge)[1] > 0 for r, b, n, ridge in cases[:n_fixed])
    assert saturating > n_fixed  # the random ones reach the saturations too


def test_batch_kernel_solve_equals_python_without_fallback() -> None:
    """ecu.batch._solve_normal (the numba int64 mirror) gives the same on every n = 10 case
    and, on int32 words (the estimator's), no longer hands any to the Python: its fallback
    flag stays clear. (It is left only for a right-hand side that shifts to INT64_MIN,
    which int32 words cannot reach; larger words may, and are then not compared.)"""
    from ecu.batch import _solve_normal

    compared = 0
    for index, (r, b, n, ridge) in enumerate(_cases()):
        if n != 10:
            continue
        sat = np.zeros(4, np.int64)
        flag = np.zeros(1, np.int64)
        th = np.zeros(10, np.int64)
        e = np.zeros(10, np.int64)
        e_r = _solve_normal(np.array(r, np.int64), np.array(b, np.int64), ridge, sat, 0, flag,
                            th, e)
        want, want_count = _python(r, b, n, ridge)
        if max(abs(v) for v in r + b) < 2**31:
            assert flag[0] == 0, f"case {index}"
        elif flag[0]:
            continue
        assert [*th.tolist(), *e.tolist(), int(e_r)] == want, f"case {index}"
        assert int(sat[0]) == want_count, f"case {index}"
        compared += 1
    assert compared >= 160
