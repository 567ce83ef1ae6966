/* Shockbench normal-equation solve in C99: ecu/core/linsolve.py's solve_normal_q30 (LDL^T
 * in Q30 with a ridge), bit for bit, in int64 arithmetic only: every product saturates
 * (sb_mul_s64_sat) and every running sum saturates at each step, as in the Python.
 * tests/test_c_linsolve.py compares it with the Python on the full suite's ill-conditioned
 * solves and on random systems, built with -fsanitize=undefined. */
#ifndef SHOCKBENCH_LINSOLVE_H
#define SHOCKBENCH_LINSOLVE_H

#include <stdint.h>

#include "shockbench_fixmath.h"

#define SB_SOLVE_MAX_N 10

/* bitlen_u64: significant bits of an unsigned 64-bit value, 0 for 0. */
static inline int sb_bitlen_u64(uint64_t x) {
    uint32_t hi = (uint32_t)(x >> 32);
    if (hi) return 64 - sb_clz32(hi);
    return 32 - sb_clz32((uint32_t)x);
}

static inline int64_t sb_sat_add64(int64_t a, int64_t b, uint8_t *sat) {
    if (b > 0 && a > INT64_MAX - b) { sb_hit(sat); return INT64_MAX; }
    if (b < 0 && a < INT64_MIN - b) { sb_hit(sat); return INT64_MIN; }
    return a + b;
}

/* shift_signed: x * 2^-e, rounded (e > 0), or a saturating left shift (e < 0). */
static inline int64_t sb_shift_signed(int64_t x, int e, uint8_t *sat) {
    int n;
    if (e > 0) return e < 63 ? sb_rshift_round(x, e) : 0;
    if (e == 0) return x;
    n = -e;
    if (n < 63) {
        if (x > sb_asr64(INT64_MAX, n)) { sb_hit(sat); return INT64_MAX; }
        if (x < sb_asr64(INT64_MIN, n)) { sb_hit(sat); return INT64_MIN; }
        return x * (int64_t)(UINT64_C(1) << n);
    }
    if (x > 1) { sb_hit(sat); return INT64_MAX; }
    if (x < -2) { sb_hit(sat); return INT64_MIN; }
    return x == -2 ? INT64_MIN : x * (INT64_C(1) << 62);
}

/* acc - rshift_round(product, 30), saturated (linsolve._sub_q30). */
static inline int64_t sb_sub_q30(int64_t acc, int64_t product, uint8_t *sat) {
    int64_t q = sb_rshift_round(product, 30);
    if (q > 0 && acc < INT64_MIN + q) { sb_hit(sat); return INT64_MIN; }
    if (q < 0 && acc > INT64_MAX + q) { sb_hit(sat); return INT64_MAX; }
    return acc - q;
}

/* recip = floor(2^61 / m) with m = d << z normalised to [2^30, 2^31); d > 0. */
static inline int64_t sb_recip(int64_t d, int *z_out) {
    int z = 33 - sb_bitlen_u64((uint64_t)d);
    uint64_t m = z >= 0 ? (uint64_t)d << z : (uint64_t)d >> (-z);
    while (m >= (UINT64_C(1) << 31)) { m >>= 1; z--; }
    while (m < (UINT64_C(1) << 30)) { m <<= 1; z++; }
    *z_out = z;
    return (int64_t)sb_udiv_frac(UINT32_C(1) << 30, (uint32_t)m, 31);
}

/* solve_normal_q30: R theta = rhs for the n x n symmetric R given as its upper triangle
 * row by row (n (n + 1) / 2 words), n <= SB_SOLVE_MAX_N. theta_i = th[i] 2^(e_r - e[i] - 30).
 * Returns e_r; saturations are counted in sat. */
static inline int sb_solve_normal_q30(const int64_t *r_upper, const int64_t *rhs, int n,
                                      int64_t ridge, int64_t *th, int *e, uint8_t *sat) {
    int64_t a[SB_SOLVE_MAX_N][SB_SOLVE_MAX_N], lo[SB_SOLVE_MAX_N][SB_SOLVE_MAX_N];
    int64_t w[SB_SOLVE_MAX_N][SB_SOLVE_MAX_N];
    int64_t d[SB_SOLVE_MAX_N], rec[SB_SOLVE_MAX_N], b[SB_SOLVE_MAX_N], y[SB_SOLVE_MAX_N];
    int zr[SB_SOLVE_MAX_N];
    int i, j, k, idx = 0, e_r, pre, bits;
    uint64_t rmax = 0, mag;
    int64_t s, t, yi;
    for (i = 0; i < n; i++) {
        int64_t rii = r_upper[idx];
        bits = rii > 0 ? sb_bitlen_u64((uint64_t)rii) : 0;
        e[i] = bits > 0 ? (int)sb_asr64(bits - 29, 1) : -15;
        idx += n - i;
    }
    idx = 0;
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) { lo[i][j] = 0; w[i][j] = 0; }
    }
    for (i = 0; i < n; i++) {
        for (j = i; j < n; j++) {
            a[i][j] = a[j][i] = sb_shift_signed(r_upper[idx], e[i] + e[j], sat);
            idx++;
        }
        a[i][i] = sb_sat_add64(a[i][i], ridge, sat);
    }
    for (i = 0; i < n; i++) {
        t = sb_shift_signed(rhs[i], e[i], sat);
        mag = t < 0 ? (uint64_t)0 - (uint64_t)t : (uint64_t)t;
        if (mag > rmax) rmax = mag;
    }
    e_r = rmax > 0 ? sb_bitlen_u64(rmax) - 30 : 0;
    for (i = 0; i < n; i++) {
        b[i] = sb_shift_signed(sb_shift_signed(rhs[i], e[i], sat), e_r, sat);
    }
    for (j = 0; j < n; j++) {
        s = a[j][j];
        for (k = 0; k < j; k++) s = sb_sub_q30(s, sb_mul_s64_sat(lo[j][k], w[j][k], sat), sat);
        if (s < sb_asr64(ridge, 1) || s <= 0) s = ridge > 0 ? ridge : 1;
        d[j] = s;
        rec[j] = sb_recip(s, &zr[j]);
        for (i = j + 1; i < n; i++) {
            t = a[i][j];
            for (k = 0; k < j; k++) t = sb_sub_q30(t, sb_mul_s64_sat(lo[i][k], w[j][k], sat), sat);
            lo[i][j] = sb_shift_signed(sb_mul_s64_sat(t, rec[j], sat), 31 - zr[j], sat);
        }
        for (i = j + 1; i < n; i++) {
            w[i][j] = sb_rshift_round(sb_mul_s64_sat(lo[i][j], d[j], sat), 30);
        }
    }
    for (i = 0; i < n; i++) {
        t = b[i];
        for (k = 0; k < i; k++) t = sb_sub_q30(t, sb_mul_s64_sat(lo[i][k], y[k], sat), sat);
        y[i] = t;
    }
    for (i = 0; i < n; i++) {
        yi = y[i];
        pre = 0;
        while (sb_asr64(yi, pre) >= (INT64_C(1) << 32) || sb_asr64(yi, pre) < -(INT64_C(1) << 32)) {
            pre++;
        }
        th[i] = sb_shift_signed(sb_mul_s64_sat(sb_asr64(yi, pre), rec[i], sat),
                                31 - zr[i] - pre, sat);
    }
    for (i = n - 1; i >= 0; i--) {
        t = th[i];
        for (k = i + 1; k < n; k++) t = sb_sub_q30(t, sb_mul_s64_sat(lo[k][i], th[k], sat), sat);
        th[i] = t;
    }
    return e_r;
}

#endif /* SHOCKBENCH_LINSOLVE_H */
