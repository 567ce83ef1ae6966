"""Integer solve of small symmetric normal equations (LDL^T in Q30), off the sample path.

Run once per solve period (1 s): ``n`` reciprocals by shift-subtract division
(``fixmath.udiv_frac``, 32 iterations each), about ``n**3/6 + 2 n**2`` 64-bit
multiply-accumulates. Every loop is bounded by ``n``.
"""

from __future__ import annotations

from ecu.core.fixmath import (
    S64_MAX,
    S64_MIN,
    SatCounter,
    clz32,
    div_sat,
    mul_s64_sat,
    rshift_round,
    sat_s64,
    udiv_frac,
)

ONE_Q30 = 1 << 30


def bitlen_u64(x: int) -> int:
    """Number of significant bits of an unsigned 64-bit value (64 - CLZ), 0 for 0."""
    hi = (x >> 32) & 0xFFFFFFFF
    if hi:
        return 64 - clz32(hi)
    return 32 - clz32(x & 0xFFFFFFFF)


def shift_signed(x: int, e: int, sat: SatCounter) -> int:
    """x * 2**-e with rounding (e > 0) or saturating left shift (e < 0), int64."""
    if e > 0:
        return rshift_round(x, e) if e < 63 else 0
    if e < 0:
        return sat_s64(x << (-e), sat) if -e < 63 else sat_s64(x * (1 << 62), sat)
    return x


def _recip(d_q30: int) -> tuple[int, int]:
    """(recip, z) with recip = floor(2**61 / m), m = d << z normalised to [2**30, 2**31)."""
    z = 33 - bitlen_u64(d_q30)  # d has at most 33 bits here
    m = d_q30 << z if z >= 0 else d_q30 >> (-z)
    while m >= (1 << 31):  # at most one step (bounded)
        m >>= 1
        z -= 1
    while m < (1 << 30):
        m <<= 1
        z += 1
    return udiv_frac(1 << 30, m, 31), z


def solve_normal_q30(
    r_upper: list[int], rhs: list[int], n: int, ridge_q30: int, sat: SatCounter
) -> tuple[list[int], list[int], int]:
    """Solve ``R theta = rhs`` for symmetric positive semi-definite ``R`` (int64 words).

    ``r_upper`` holds the upper triangle row by row (``n*(n+1)/2`` words). Returns
    ``(theta_q30, e, e_r)`` with the true solution ``theta_i = theta_q30[i] * 2**(e_r - e[i]
    - 30)``. The matrix is normalised by powers of two to a unit-order diagonal, ``ridge_q30``
    is added to it (Tikhonov, so a regressor without excitation gives 0, not noise).

    Scaling and overflow: normalised entries are < 2**31. Every product of the
    factorisation and the substitutions saturates to int64 (`mul_s64_sat`), and every
    running sum saturates at each step (`_sub_q30`), all counted in ``sat``: the solve
    never needs more than int64. A well-conditioned system stays far inside (products below
    2**62); an ill-conditioned one, whose pivots the ridge floors, reached products of up to
    116 bits in 68 of the full suite's ~110 000 solves before the products saturated
    (docs/firmware.md).
    """
    # Diagonal exponents: R_ii >> 2 e_i lands in [2**28, 2**30).
    e = [0] * n
    idx = 0
    diag_idx = [0] * n
    for i in range(n):
        diag_idx[i] = idx
        rii = r_upper[idx]
        b = bitlen_u64(rii) if rii > 0 else 0
        e[i] = (b - 29) >> 1 if b > 0 else -15
        idx += n - i
    # Normalised full matrix A (Q30), rhs exponent e_r so |rhs'| < 2**30.
    a = [[0] * n for _ in range(n)]
    idx = 0
    for i in range(n):
        for j in range(i, n):
            v = shift_signed(r_upper[idx], e[i] + e[j], sat)
            a[i][j] = v
            a[j][i] = v
            idx += 1
        a[i][i] = sat_s64(a[i][i] + ridge_q30, sat)
    rmax = 0
    for i in range(n):
        t = shift_signed(rhs[i], e[i], sat)
        t = -t if t < 0 else t
        if t > rmax:
            rmax = t
    e_r = bitlen_u64(rmax) - 30 if rmax > 0 else 0
    b_q30 = [shift_signed(shift_signed(rhs[i], e[i], sat), e_r, sat) for i in range(n)]
    # LDL^T, L unit lower (Q30), d (Q30); w[j][k] = L[j][k] * d[k].
    lo = [[0] * n for _ in range(n)]
    d = [0] * n
    rz = [(0, 0)] * n
    w = [[0] * n for _ in range(n)]
    for j in range(n):
        wj = w[j]
        lj = lo[j]
        s = a[j][j]
        for k in range(j):
            s = _sub_q30(s, mul_s64_sat(lj[k], wj[k], sat), sat)
        if s < (ridge_q30 >> 1) or s <= 0:
            s = ridge_q30 if ridge_q30 > 0 else 1
        d[j] = s
        rz[j] = _recip(s)
        rec, z = rz[j]
        for i in range(j + 1, n):
            li = lo[i]
            t = a[i][j]
            for k in range(j):
                t = _sub_q30(t, mul_s64_sat(li[k], wj[k], sat), sat)
            li[j] = shift_signed(mul_s64_sat(t, rec, sat), 31 - z, sat)
        for i in range(j + 1, n):
            w[i][j] = rshift_round(mul_s64_sat(lo[i][j], d[j], sat), 30)
    # Forward, diagonal, backward substitution.
    y = [0] * n
    for i in range(n):
        t = b_q30[i]
        li = lo[i]
        for k in range(i):
            t = _sub_q30(t, mul_s64_sat(li[k], y[k], sat), sat)
        y[i] = t
    zq = [0] * n
    for i in range(n):
        rec, z = rz[i]
        yi = y[i]
        # keep the product in 64 bits: |y| < 2**32 after a clipping pre-shift
        pre = 0
        while (yi >> pre) >= (1 << 32) or (yi >> pre) < -(1 << 32):
            pre += 1
        zq[i] = shift_signed(sat_s64((yi >> pre) * rec, sat), 31 - z - pre, sat)
    th = [0] * n
    for i in range(n - 1, -1, -1):
        t = zq[i]
        for k in range(i + 1, n):
            t = _sub_q30(t, mul_s64_sat(lo[k][i], th[k], sat), sat)
        th[i] = t
    return th, e, e_r


def _sub_q30(acc_s64: int, product_s64: int, sat: SatCounter) -> int:
    """``acc - product * 2**-30`` (rounded), saturated to int64 (counted)."""
    return sat_s64(acc_s64 - rshift_round(product_s64, 30), sat)


def ratio_q16(num: int, den: int, exp2: int, sat: SatCounter) -> int:
    """``num / den * 2**exp2`` in Q16, signed 32-bit result (saturated, counted).

    Both operands are pre-shifted to int32 so the 32-iteration divider applies.
    """
    if den == 0:
        sat.hit()
        return 0
    s = 0
    while (num >> s) >= (1 << 30) or (num >> s) < -(1 << 30) or (den >> s) >= (1 << 30) or (
            den >> s) < -(1 << 30):
        s += 1
    n32 = num >> s
    d32 = den >> s
    if d32 == 0:
        sat.hit()
        return 0
    # frac bits: 16 + exp2 if non-negative; else divide and shift right afterwards.
    fb = 16 + exp2
    if 0 <= fb <= 30:
        return div_sat(n32, d32, fb, 32, sat)
    if fb > 30:
        q = div_sat(n32, d32, 30, 32, sat)
        return _clip32(shift_signed(q, 30 - fb, sat), sat)
    q = div_sat(n32, d32, 0, 32, sat)
    return _clip32(shift_signed(q, -fb, sat), sat)


def _clip32(x: int, sat: SatCounter) -> int:
    if x > 0x7FFFFFFF:
        sat.hit()
        return 0x7FFFFFFF
    if x < -0x80000000:
        sat.hit()
        return -0x80000000
    return x


__all__ = ["solve_normal_q30", "ratio_q16", "bitlen_u64", "S64_MAX", "S64_MIN", "ONE_Q30"]
