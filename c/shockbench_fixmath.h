/* Shockbench fixed-point primitives in C99: the same results as ecu/core/fixmath.py, bit for
 * bit, for firmware ported from the Python core (tests/test_c_fixmath.py compares them on
 * random and edge operands, built with -fsanitize=undefined).
 *
 * Conventions (docs/firmware.md):
 * - round half up: (x + 2^(n-1)) >> n; a right shift of a negative value floors. C leaves
 *   >> of a negative value implementation-defined, so sb_asr64 spells the floor out.
 * - every saturating function takes a counter (NULL: not counted) bumped on each clip,
 *   saturating at 255 like ecu.core.fixmath.SatCounter.
 * - operand ranges are those the Python docstrings state; outside them the Python raises
 *   ValueError where this header has no check (a caller bug either way).
 */
#ifndef SHOCKBENCH_FIXMATH_H
#define SHOCKBENCH_FIXMATH_H

#include <stdint.h>

#define SB_UDIV_ITERATIONS 32
#define SB_ISQRT_ITERATIONS 32

static inline void sb_hit(uint8_t *counter) {
    if (counter != 0 && *counter < 255u) {
        (*counter)++;
    }
}

/* Arithmetic right shift (floor), n = 0..63, without implementation-defined behaviour. */
static inline int64_t sb_asr64(int64_t x, int n) {
    return x >= 0 ? (int64_t)((uint64_t)x >> n) : (int64_t)~(~(uint64_t)x >> n);
}

/* ssat: signed saturation of x to a bits-wide word, bits = 1..64 (ARM SSAT). */
static inline int64_t sb_ssat(int64_t x, int bits, uint8_t *counter) {
    int64_t hi = bits == 64 ? INT64_MAX : (int64_t)((UINT64_C(1) << (bits - 1)) - 1u);
    int64_t lo = -hi - 1;
    if (x > hi) { sb_hit(counter); return hi; }
    if (x < lo) { sb_hit(counter); return lo; }
    return x;
}

/* usat: unsigned saturation to 0 .. 2^bits - 1, bits = 1..63 here. */
static inline int64_t sb_usat(int64_t x, int bits, uint8_t *counter) {
    int64_t hi = (int64_t)((UINT64_C(1) << bits) - 1u);
    if (x > hi) { sb_hit(counter); return hi; }
    if (x < 0) { sb_hit(counter); return 0; }
    return x;
}

/* rshift_round: (x + 2^(n-1)) >> n, n = 0..63, for every int64 x: formed as
 * (x >> n) + bit n-1 of x, so the rounding add cannot overflow. */
static inline int64_t sb_rshift_round(int64_t x, int n) {
    if (n == 0) return x;
    return sb_asr64(x, n) + (int64_t)(((uint64_t)x >> (n - 1)) & 1u);
}

/* mul_q15: sat_q15((a * b + 2^14) >> 15). */
static inline int16_t sb_mul_q15(int16_t a, int16_t b, uint8_t *counter) {
    int64_t p = (int64_t)a * b;
    return (int16_t)sb_ssat(sb_asr64(p + (1 << 14), 15), 16, counter);
}

/* mul_q31: sat_q31((a * b + 2^30) >> 31). */
static inline int32_t sb_mul_q31(int32_t a, int32_t b, uint8_t *counter) {
    int64_t p = (int64_t)a * b;
    return (int32_t)sb_ssat(sb_asr64(p + (INT64_C(1) << 30), 31), 32, counter);
}

/* mul_shift: ssat(rshift_round(a * b, shift), bits); a, b of at most 32 bits each. */
static inline int64_t sb_mul_shift(int64_t a, int64_t b, int shift, int bits,
                                   uint8_t *counter) {
    return sb_ssat(sb_rshift_round(a * b, shift), bits, counter);
}

/* mul_s64_sat: a * b saturated to int64 (counted), exact where it fits. The magnitude test
 * forms the 128-bit product from 32-bit halves: no division. */
static inline int64_t sb_mul_s64_sat(int64_t a, int64_t b, uint8_t *counter) {
    uint64_t ua, ub, lim, a_hi, b_hi, cross, low, p;
    int neg;
    if (a == 0 || b == 0) return 0;
    neg = (a < 0) != (b < 0);
    ua = a < 0 ? (uint64_t)0 - (uint64_t)a : (uint64_t)a;
    ub = b < 0 ? (uint64_t)0 - (uint64_t)b : (uint64_t)b;
    lim = neg ? UINT64_C(1) << 63 : (uint64_t)INT64_MAX;
    a_hi = ua >> 32;
    b_hi = ub >> 32;
    /* both high halves set: >= 2^64; else one cross product, below 2^64 */
    cross = a_hi && b_hi ? UINT64_MAX
                         : a_hi * (ub & 0xFFFFFFFFu) + b_hi * (ua & 0xFFFFFFFFu);
    low = (ua & 0xFFFFFFFFu) * (ub & 0xFFFFFFFFu);
    p = (cross << 32) + low; /* the product mod 2^64 */
    if ((cross >> 32) != 0 || p < low || p > lim) {
        sb_hit(counter);
        return neg ? INT64_MIN : INT64_MAX;
    }
    if (!neg) return (int64_t)p;
    return p == UINT64_C(1) << 63 ? INT64_MIN : -(int64_t)p;
}

/* x % p == 0 without a division, for p = 2^shift * d (d odd) and the offline constants
 * odd_inv = d^-1 mod 2^32, odd_max = (2^32 - 1) / d that `shockbench calibrate --c-header`
 * derives for the calibration's tick periods (Hacker's Delight 10-17). */
static inline int sb_is_multiple_u32(uint32_t x, uint32_t odd_inv_u32, uint32_t odd_max_u32,
                                     int shift) {
    return (x & ((UINT32_C(1) << shift) - 1u)) == 0
           && (uint32_t)((x >> shift) * odd_inv_u32) <= odd_max_u32;
}

/* mac_s64: acc + a * b clipped to int64 (a, b int32, so a * b cannot overflow). */
static inline int64_t sb_mac_s64(int64_t acc, int32_t a, int32_t b, uint8_t *counter) {
    int64_t p = (int64_t)a * b;
    if (p > 0 && acc > INT64_MAX - p) { sb_hit(counter); return INT64_MAX; }
    if (p < 0 && acc < INT64_MIN - p) { sb_hit(counter); return INT64_MIN; }
    return acc + p;
}

/* clz32: leading zeros of a 32-bit value, clz32(0) = 32. */
static inline int sb_clz32(uint32_t x) {
    int n = 0;
    uint32_t probe = UINT32_C(1) << 31;
    while (n < 32 && !(x & probe)) { n++; probe >>= 1; }
    return n;
}

/* udiv_frac: floor(num * 2^frac_bits / den) in 32 shift-subtract steps; UINT32_MAX when the
 * quotient needs more than 32 bits. den > 0, frac_bits = 0..31. */
static inline uint32_t sb_udiv_frac(uint32_t num, uint32_t den, int frac_bits) {
    uint64_t dividend = (uint64_t)num << frac_bits;
    uint64_t rem = dividend >> 32;
    uint32_t quo = 0;
    int i;
    if (rem >= den) return UINT32_MAX;
    for (i = 0; i < SB_UDIV_ITERATIONS; i++) {
        rem = (rem << 1) | ((dividend >> (31 - i)) & 1u);
        quo <<= 1;
        if (rem >= den) { rem -= den; quo |= 1u; }
    }
    return quo;
}

/* div_sat: num / den with frac_bits (0..30) fraction bits, rounded half away from zero,
 * saturated to bits (2..32); den == 0 clips to the bound with num's sign (0 / 0 is 0). */
static inline int64_t sb_div_sat(int32_t num, int32_t den, int frac_bits, int bits,
                                 uint8_t *counter) {
    int neg;
    uint32_t n_abs, d_abs, q2;
    int64_t mag;
    if (den == 0) {
        if (num == 0) return 0;
        sb_hit(counter);
        return sb_ssat(num > 0 ? INT64_MAX : INT64_MIN, bits, 0);
    }
    neg = (num < 0) != (den < 0);
    n_abs = num < 0 ? (uint32_t)0 - (uint32_t)num : (uint32_t)num;
    d_abs = den < 0 ? (uint32_t)0 - (uint32_t)den : (uint32_t)den;
    q2 = sb_udiv_frac(n_abs, d_abs, frac_bits + 1);
    if (q2 == UINT32_MAX) {
        sb_hit(counter);
        return sb_ssat(neg ? -INT64_MAX : INT64_MAX, bits, 0);
    }
    mag = (int64_t)(((uint64_t)q2 + 1u) >> 1);
    return sb_ssat(neg ? -mag : mag, bits, counter);
}

/* isqrt_u64: floor(sqrt(x)) in 32 bitwise steps. */
static inline uint32_t sb_isqrt_u64(uint64_t x) {
    uint64_t res = 0, bit = UINT64_C(1) << 62, rem = x, trial;
    int i;
    for (i = 0; i < SB_ISQRT_ITERATIONS; i++) {
        trial = res + bit;
        res >>= 1;
        if (rem >= trial) { rem -= trial; res += bit; }
        bit >>= 2;
    }
    return (uint32_t)res;
}

/* isqrt_round_u64: sqrt(x) rounded to nearest (result <= 2^32). */
static inline uint64_t sb_isqrt_round_u64(uint64_t x) {
    uint64_t r = sb_isqrt_u64(x);
    return x - r * r > r ? r + 1u : r;
}

/* hp1_cascade: n first-order high-passes y = y - ((y + half) >> k) + x - x_prev, int32
 * stores saturated (counted). st = {x_prev, y0 .. y(n-1)}: n + 1 words. */
static inline int32_t sb_hp1_cascade(int32_t *st, int n, int32_t x, int k, int32_t half,
                                     uint8_t *counter) {
    int64_t xp = st[0], xi = x, y_old, y;
    int i;
    st[0] = x;
    for (i = 1; i <= n; i++) {
        y_old = st[i];
        y = y_old - sb_asr64(y_old + half, k) + xi - xp;
        if (y > INT32_MAX || y < INT32_MIN) y = sb_ssat(y, 32, counter);
        st[i] = (int32_t)y;
        xp = y_old;
        xi = y;
    }
    return (int32_t)xi;
}

#endif /* SHOCKBENCH_FIXMATH_H */
