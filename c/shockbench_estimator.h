/* Shockbench damper-health estimator in C99: ecu/core/estimator.py's DamperEstimator (the
 * per-axle least squares on the body force balance, its gates, the 1 s solves, the load
 * and health rescalings and the corner states), state for state the same as the Python
 * (tests/test_c_estimator.py runs both on simulated drives and pathological inputs, built
 * with -fsanitize=undefined, and compares every state word every 100 ticks).
 *
 * Use: include stdint.h, the calibration header that `shockbench calibrate --c-header
 * FILE.h` writes (shockbench_calibration_t), then this header. sb_est_init once, then
 * sb_est_step once per 200 Hz tick. Set est->ride_trusted[c] before a step, as EcuCore does
 * from its ride-height plausibility monitor. No dynamic allocation, no floating point, no
 * division instruction (sb_div_sat is 32 shift-subtract steps), bounded work per tick: the
 * loops run over the 4 corners, the 10 regressors and the two 8-point tables.
 *
 * Formats are those of the Python's names and docs/estimator.md; the declared words of
 * benchmarks/bench_ecu.py (STATE_WORDS) are the C types here. Two differences: `ticks` is
 * a uint32_t, so after 2^32 ticks (248 days of uninterrupted ticks) it wraps and the
 * corners show INIT for the warm-up again (the Python's counter does not wrap); and
 * sb_est_init refuses a calibration whose sums could leave int64 (see there), where the
 * Python would form them exactly.
 */
#ifndef SHOCKBENCH_ESTIMATOR_H
#define SHOCKBENCH_ESTIMATOR_H

#include <stdint.h>

#include "shockbench_fixmath.h"
#include "shockbench_linsolve.h"

#ifndef SHOCKBENCH_CALIBRATION_H
#error "include the calibration header (shockbench calibrate --c-header) before shockbench_estimator.h"
#endif

#define SB_EST_CORNERS 4
#define SB_EST_REGRESSORS 10 /* per axle: X_L X_R D_L D_R F_L F_R A_L A_R, other axle, stop */
/* ticks % cal->FIELD == 0 for a tick period FIELD, without a division (the calibration
 * header's derived constants; sb_is_multiple_u32). */
#define SB_CAL_IS_MULTIPLE(x, cal, field)                                                  \
    sb_is_multiple_u32((x), (cal)->field##_odd_inv_u32, (cal)->field##_odd_max_u32,         \
                       (int)(cal)->field##_pow2_shift)

#define SB_EST_TRI (SB_EST_REGRESSORS * (SB_EST_REGRESSORS + 1) / 2)
#define SB_EST_NE_SHIFT_MIN 10
#define SB_EST_NE_DIAG_BITS 26

/* Corner states (DBC DAMPER_STATUS STATE value table). */
enum sb_est_state {
    SB_INIT = 0, SB_LEARNING = 1, SB_OK = 2, SB_WORN = 3, SB_NOT_ENOUGH_EXCITATION = 4,
    SB_ROAD_TOO_ROUGH = 5, SB_SENSOR_FAULT = 6, SB_NO_VERDICT_LOAD = 7
};

/* One biquad (second-order section) state, Direct Form I: x[n-1], x[n-2], y[n-1], y[n-2]. */
typedef struct {
    int32_t state_q31[4];
} sb_biquad1_t;

typedef struct {
    /* members ordered by word size (no padding inside); formats as in the Python names */
    /* -- int64 -- */
    int64_t vdc[SB_EST_CORNERS]; /* velocity estimate: mean of a_rel * 2^vshift */
    int64_t vms[SB_EST_CORNERS]; /* EMA of v^2, q8v^2 */
    /* -- int32 -- */
    int32_t xc[SB_EST_CORNERS][6]; /* X chain: HP1, HP1, I, I (y1 xp1 y2 xp2 i1 i2), then LP */
    sb_biquad1_t lp_x[SB_EST_CORNERS];
    int32_t xh[SB_EST_CORNERS][2]; /* X[n-1], X[n-2] */
    int32_t vhp_prev[SB_EST_CORNERS];
    int32_t vhat_q8v[SB_EST_CORNERS];
    /* band-pass (HP1^4 then LP) of remainder, friction, axle body acceleration, hinge */
    int32_t bp_r[SB_EST_CORNERS][5];
    int32_t bp_f[SB_EST_CORNERS][5];
    sb_biquad1_t lp_r[SB_EST_CORNERS];
    sb_biquad1_t lp_f[SB_EST_CORNERS];
    int32_t bp_y[2][5];
    sb_biquad1_t lp_y[2];
    int32_t bp_h[2][5];
    sb_biquad1_t lp_h[2];
    int32_t bush_s32[SB_EST_CORNERS][4]; /* top-mount lead-lag: damper x1 y1, friction x1 y1 */
    int32_t rr_s32[2][SB_EST_TRI]; /* scaled normal equations per axle */
    int32_t ry_s32[2][SB_EST_REGRESSORS];
    uint32_t ticks;
    uint32_t valid_ticks[2];
    int32_t rh_acc_s32[SB_EST_CORNERS]; /* ride-height mean * 2^rh_ema_shift */
    uint32_t vrel_rms_q8v[SB_EST_CORNERS];
    /* reciprocals, computed once by sb_est_init (constants) */
    int32_t period_recip_q23;
    int32_t conf_data_q30;
    int32_t conf_spread_q30;
    int32_t fade_recip_q16;
    /* -- int16 -- */
    int16_t prev_body_q4_11[SB_EST_CORNERS];
    int16_t prev_wheel_q4_11[SB_EST_CORNERS];
    uint16_t n_acc[2];
    uint16_t holdoff[2];
    uint16_t rough_hold[SB_EST_CORNERS];
    uint16_t stop_ticks[SB_EST_CORNERS];
    int16_t stop_frac_q15[SB_EST_CORNERS];
    uint16_t health_uq15[SB_EST_CORNERS];
    uint16_t h_ema_uq15[SB_EST_CORNERS];
    uint16_t hw_ema_uq15[SB_EST_CORNERS];
    uint16_t spread_uq15[SB_EST_CORNERS];
    uint16_t n_est[SB_EST_CORNERS];
    uint16_t ms_est_kg[SB_EST_CORNERS];
    uint16_t ms_gate_kg[SB_EST_CORNERS];
    uint16_t rh_n_u16[SB_EST_CORNERS];
    int16_t rh_held_s16[SB_EST_CORNERS];
    /* -- int8 -- */
    uint8_t rs_u8[2][SB_EST_REGRESSORS];
    uint8_t ys_u8[2];
    uint8_t vshift;
    uint8_t ride_trusted[SB_EST_CORNERS]; /* set by the caller before each step */
    uint8_t conf_halfpct[SB_EST_CORNERS];
    uint8_t verdict[SB_EST_CORNERS];
    uint8_t state[SB_EST_CORNERS];
    uint8_t sat[SB_EST_CORNERS]; /* sticky saturation counters, 255 at most */
    uint8_t fitted[SB_EST_CORNERS]; /* variant coding (constant) */
} sb_est_t;

/* ------------------------------------------------------------------ helpers */

/* Zero n bytes at p (a struct's reset, as a firmware's init clears its RAM). */
static inline void sb_zero_bytes(void *p, unsigned long n) {
    unsigned char *raw = (unsigned char *)p;
    unsigned long i;
    for (i = 0; i < n; i++) raw[i] = 0;
}

/* x * 2^n for 0 <= n <= 62 where the product fits (a left shift of a negative value is
 * undefined in C; the Python's << is this product). */
static inline int64_t sb_est_shl(int64_t x, int n) {
    return x * (INT64_C(1) << n);
}

static inline int32_t sb_est_q31(int64_t x, uint8_t *sat) {
    if (x > INT32_MAX || x < INT32_MIN) return (int32_t)sb_ssat(x, 32, sat);
    return (int32_t)x;
}

/* One stage of ecu.core.biquad.BiquadCascadeDf1Q31 with rounding. The five-term sum is
 * formed in int64: sb_est_init refuses coefficients whose magnitudes sum to 2^32 or more,
 * so with int32 operands it cannot overflow (the Python forms it exactly, then clips). */
static inline int32_t sb_est_biquad(sb_biquad1_t *f, int64_t x_in,
                                    const shockbench_calibration_t *cal, uint8_t *sat) {
    const int32_t *co = cal->lp_stage_q31;
    int shift = 31 - cal->lp_post_shift;
    int32_t *st = f->state_q31;
    int32_t x = sb_est_q31(x_in, sat);
    int64_t acc = (int64_t)co[0] * x + (int64_t)co[1] * st[0] + (int64_t)co[2] * st[1]
                  + (int64_t)co[3] * st[2] + (int64_t)co[4] * st[3];
    int32_t y = sb_est_q31(shift > 0 ? sb_asr64(acc + (INT64_C(1) << (shift - 1)), shift)
                                     : acc, sat);
    st[1] = st[0];
    st[0] = x;
    st[3] = st[2];
    st[2] = y;
    return y;
}

/* Top-mount bush lead-lag y = b0 x + b1 x1 + na1 y1 (Q30, rounded), int32 store (counted). */
static inline int32_t sb_est_bush(int32_t *st, int32_t x, const shockbench_calibration_t *cal,
                                  uint8_t *sat) {
    int64_t y = sb_asr64((int64_t)cal->bush_b0_q30 * x + (int64_t)cal->bush_b1_q30 * st[0]
                         + (int64_t)cal->bush_na1_q30 * st[1] + (INT64_C(1) << 29), 30);
    int32_t y32 = sb_est_q31(y, sat);
    st[0] = x;
    st[1] = y32;
    return y32;
}

/* linsolve.ratio_q16: num / den * 2^exp2 in Q16, int32 (saturated, counted). */
static inline int64_t sb_ratio_q16(int64_t num, int64_t den, int exp2, uint8_t *sat) {
    const int64_t lim = INT64_C(1) << 30;
    int s = 0, fb;
    int64_t n32, d32, q;
    if (den == 0) { sb_hit(sat); return 0; }
    while (sb_asr64(num, s) >= lim || sb_asr64(num, s) < -lim || sb_asr64(den, s) >= lim
           || sb_asr64(den, s) < -lim) {
        s++;
    }
    n32 = sb_asr64(num, s);
    d32 = sb_asr64(den, s);
    if (d32 == 0) { sb_hit(sat); return 0; }
    fb = 16 + exp2;
    if (fb >= 0 && fb <= 30) return sb_div_sat((int32_t)n32, (int32_t)d32, fb, 32, sat);
    if (fb > 30) {
        q = sb_div_sat((int32_t)n32, (int32_t)d32, 30, 32, sat);
        return sb_ssat(sb_shift_signed(q, 30 - fb, sat), 32, sat);
    }
    q = sb_div_sat((int32_t)n32, (int32_t)d32, 0, 32, sat);
    return sb_ssat(sb_shift_signed(q, -fb, sat), 32, sat);
}

/* h * load / ms (Q15 factor, rounded) when 0 < ms < load, saturated to u16. */
static inline int64_t sb_est_raise_to_load(int64_t h_q15, int64_t load_kg, int64_t ms_kg) {
    int64_t f_q15;
    if (!(0 < ms_kg && ms_kg < load_kg)) return h_q15;
    f_q15 = sb_div_sat((int32_t)load_kg, (int32_t)ms_kg, 15, 32, 0);
    h_q15 = sb_asr64(h_q15 * f_q15 + (1 << 14), 15);
    return h_q15 > 65535 ? 65535 : h_q15;
}

/* h * (1 + share * (load / ms - 1)) when 0 < ms < load, saturated to u16. */
static inline int64_t sb_est_raise_share_to_load(int64_t h_q15, int64_t load_kg, int64_t ms_kg,
                                                 int64_t share_q15) {
    int64_t f_q15;
    if (!(0 < ms_kg && ms_kg < load_kg)) return h_q15;
    f_q15 = sb_div_sat((int32_t)load_kg, (int32_t)ms_kg, 15, 32, 0);
    f_q15 = 32768 + sb_asr64(share_q15 * (f_q15 - 32768) + (1 << 14), 15);
    h_q15 = sb_asr64(h_q15 * f_q15 + (1 << 14), 15);
    return h_q15 > 65535 ? 65535 : h_q15;
}

/* h * load / ms when 0 < load < ms (the reported health only). */
static inline int64_t sb_est_lower_to_load(int64_t h_q15, int64_t load_kg, int64_t ms_kg) {
    if (!(0 < load_kg && load_kg < ms_kg)) return h_q15;
    return sb_asr64(h_q15 * sb_div_sat((int32_t)load_kg, (int32_t)ms_kg, 15, 32, 0)
                    + (1 << 14), 15);
}

/* ------------------------------------------------------------------ ride height */

static inline int32_t sb_est_rh_mean_raw(const sb_est_t *e, const shockbench_calibration_t *cal,
                                         int c) {
    return (int32_t)sb_rshift_round(e->rh_acc_s32[c], cal->rh_ema_shift);
}

static inline int sb_est_rh_ready(const sb_est_t *e, const shockbench_calibration_t *cal,
                                  int c) {
    return e->ride_trusted[c] && e->rh_n_u16[c] >= cal->rh_min_samples;
}

static inline int sb_est_rh_settled_at(const sb_est_t *e, const shockbench_calibration_t *cal,
                                       int c, int32_t limit_raw) {
    return sb_est_rh_ready(e, cal, c) && sb_est_rh_mean_raw(e, cal, c) >= limit_raw;
}

static inline int sb_est_rh_past_load_range(const sb_est_t *e,
                                            const shockbench_calibration_t *cal, int c) {
    return sb_est_rh_settled_at(e, cal, c, cal->rh_max_raw[c]);
}

static inline int sb_est_rh_on_stop(const sb_est_t *e, const shockbench_calibration_t *cal,
                                    int c) {
    return sb_est_rh_settled_at(e, cal, c, cal->rh_contact_raw[c]);
}

/* Ride-height EMA after the damper-jacking correction (DamperEstimator._ride). */
static inline void sb_est_ride(sb_est_t *e, const shockbench_calibration_t *cal, int c,
                               int32_t r_s12) {
    int k = cal->rh_ema_shift;
    int32_t n = e->rh_n_u16[c];
    int64_t sv = e->vrel_rms_q8v[c];
    int j = 1, s;
    int64_t f_cn, jack_raw, p, room, x, acc;
    while (j < SHOCKBENCH_CAL_RH_JACK_V_Q8V_LEN && cal->rh_jack_v_q8v[j] <= sv) j++;
    j--;
    f_cn = cal->rh_jack_force_cn[j]
           + sb_asr64((sv - cal->rh_jack_v_q8v[j]) * cal->rh_jack_slope_q24[j], 24);
    jack_raw = sb_asr64(f_cn * cal->rh_raw_per_cn_q16[c] + (1 << 15), 16);
    p = n == 0 ? r_s12 : sb_est_rh_mean_raw(e, cal, c);
    room = cal->rh_contact_raw[c] - p;
    if (room <= 0) {
        jack_raw = 0;
    } else if (room < cal->rh_jack_fade_raw) {
        jack_raw = sb_asr64(jack_raw * room * e->fade_recip_q16 + (1 << 15), 16);
    }
    x = sb_est_shl(r_s12 - jack_raw, k);
    if (n == 0) {
        acc = x;
    } else {
        s = 1;
        while (s < k && (INT32_C(1) << s) <= n) s++;
        acc = e->rh_acc_s32[c];
        acc += sb_asr64(x - acc + (INT64_C(1) << (s - 1)), s);
    }
    e->rh_acc_s32[c] = (int32_t)acc;
    if (n < 0xFFFF) e->rh_n_u16[c] = (uint16_t)(n + 1);
}

/* Drop what corner c averaged of its ride heights (DamperEstimator.forget_ride). */
static inline void sb_est_forget_ride(sb_est_t *e, int c) {
    e->rh_acc_s32[c] = 0;
    e->rh_n_u16[c] = 0;
    e->rh_held_s16[c] = 0;
}

static inline int64_t sb_est_hinge_raw(const sb_est_t *e, const shockbench_calibration_t *cal,
                                       int c) {
    int64_t d;
    if (!sb_est_rh_ready(e, cal, c)) return 0;
    if (cal->rh_contact_raw[c] - sb_est_rh_mean_raw(e, cal, c) >= cal->rh_hinge_near_raw) {
        return 0;
    }
    d = (int64_t)e->rh_held_s16[c] - cal->rh_contact_raw[c];
    return d > 0 ? d : 0;
}

/* A static ride load of corner c, or 0 where it is lighter than a clean load estimate allows. */
static inline int64_t sb_est_ride_load_trusted(const sb_est_t *e,
                                               const shockbench_calibration_t *cal, int c,
                                               int64_t m) {
    int64_t ms = e->ms_est_kg[c];
    if (m && ms >= cal->ms_min_kg[c] && sb_est_shl(m, 15) < ms * cal->rh_vs_est_min_q15) {
        return 0;
    }
    return m;
}

/* The corner load through the nominal static curve, or 0 where it is not usable. */
static inline int64_t sb_est_ride_static_load_kg(const sb_est_t *e,
                                                 const shockbench_calibration_t *cal, int c) {
    int p = c ^ 1;
    int partner = e->fitted[p];
    int64_t x, dx, m, d;
    if (!sb_est_rh_ready(e, cal, c) || (partner && !sb_est_rh_ready(e, cal, p))) return 0;
    x = sb_est_rh_mean_raw(e, cal, c);
    if (x >= cal->rh_max_raw[c]) return 0;
    if (partner) {
        dx = x - sb_est_rh_mean_raw(e, cal, p);
        if (dx > cal->rh_lr_max_raw || -dx > cal->rh_lr_max_raw) return 0;
    }
    m = cal->ms_design_kg[c] + sb_asr64(x * cal->rh_kg_per_raw_q16[c] + (1 << 15), 16);
    d = x - cal->rh_contact_raw[c];
    if (d > 0) m += sb_asr64(d * cal->rh_stop_kg_per_raw_q16[c] + (1 << 15), 16);
    if (m < cal->ms_min_kg[c] || m > 0x7FFF) return 0;
    return m;
}

static inline int64_t sb_est_ride_load_kg(const sb_est_t *e,
                                          const shockbench_calibration_t *cal, int c) {
    return sb_est_ride_load_trusted(e, cal, c, sb_est_ride_static_load_kg(e, cal, c));
}

/* The remainder table R(v) of the nominal damper curve (q8v), odd-extended by direction. */
static inline int64_t sb_est_remainder(const shockbench_calibration_t *cal, int64_t v) {
    const int32_t *vals = v >= 0 ? cal->rem_comp_q8v : cal->rem_reb_q8v;
    const int32_t *slopes = v >= 0 ? cal->rem_slope_comp_q16 : cal->rem_slope_reb_q16;
    int64_t av = v >= 0 ? v : -v, rv;
    int j = 1;
    while (j < SHOCKBENCH_CAL_REM_V_Q8V_LEN && cal->rem_v_q8v[j] <= av) j++;
    j--;
    rv = vals[j] + sb_asr64((av - cal->rem_v_q8v[j]) * slopes[j], 16);
    return v < 0 ? -rv : rv;
}

/* ------------------------------------------------------------------ init */

/* A fresh estimator; `fitted` may be 0 (all four corners fitted). Returns 0, or -1 when
 * the calibration's low-pass could overflow the int64 sum of sb_est_biquad, or -2 when the
 * damper remainder table leaves int32 for some |v| <= 2^31 (the shipped table stays below
 * 1.9e9 there). */
static inline int sb_est_init(sb_est_t *e, const shockbench_calibration_t *cal,
                              const uint8_t *fitted) {
    uint64_t coeff_sum = 0;
    int i, c, ax;
    for (i = 0; i < 5; i++) {
        int64_t w = cal->lp_stage_q31[i];
        coeff_sum += (uint64_t)(w < 0 ? -w : w);
    }
    if (coeff_sum >= (UINT64_C(1) << 32)) return -1;
    for (i = 0; i < SHOCKBENCH_CAL_REM_V_Q8V_LEN; i++) {
        int64_t v = cal->rem_v_q8v[i], r1 = sb_est_remainder(cal, v), r2 = sb_est_remainder(cal, -v);
        if (r1 > INT32_MAX || r1 < INT32_MIN || r2 > INT32_MAX || r2 < INT32_MIN) return -2;
    }
    {
        int64_t r1 = sb_est_remainder(cal, INT32_MAX), r2 = sb_est_remainder(cal, INT32_MIN);
        if (r1 > INT32_MAX || r1 < INT32_MIN || r2 > INT32_MAX || r2 < INT32_MIN) return -2;
    }
    sb_zero_bytes(e, sizeof *e);
    for (c = 0; c < SB_EST_CORNERS; c++) {
        e->fitted[c] = fitted ? (fitted[c] != 0) : 1;
        e->spread_uq15[c] = INT16_MAX; /* Q15_MAX, as the Python starts it */
        e->ride_trusted[c] = 1;
        e->verdict[c] = SB_LEARNING;
        e->state[c] = SB_INIT;
    }
    e->vshift = (uint8_t)cal->vel_shift_start;
    for (ax = 0; ax < 2; ax++) {
        for (i = 0; i < SB_EST_REGRESSORS; i++) e->rs_u8[ax][i] = SB_EST_NE_SHIFT_MIN;
        e->ys_u8[ax] = SB_EST_NE_SHIFT_MIN;
        e->holdoff[ax] = (uint16_t)cal->warmup_ticks;
    }
    e->period_recip_q23 = (int32_t)sb_div_sat(1, cal->solve_period_ticks, 23, 32, 0);
    e->conf_data_q30 = (int32_t)sb_div_sat(1, cal->conf_ticks_full > 1 ? cal->conf_ticks_full
                                                                        : 1, 30, 32, 0);
    e->conf_spread_q30 = (int32_t)sb_div_sat(
        1, cal->conf_spread_ref_q15 > 1 ? cal->conf_spread_ref_q15 : 1, 30, 32, 0);
    e->fade_recip_q16 = (int32_t)sb_div_sat(1, cal->rh_jack_fade_raw, 16, 32, 0);
    return 0;
}

/* ------------------------------------------------------------------ normal equations */

static inline void sb_est_accumulate(sb_est_t *e, int ax, const int64_t *phi, int64_t yv) {
    int32_t *rr = e->rr_s32[ax];
    int32_t *ry = e->ry_s32[ax];
    const uint8_t *rs = e->rs_u8[ax];
    int ys = e->ys_u8[ax];
    int i, j, t = 0, sh;
    for (i = 0; i < SB_EST_REGRESSORS; i++) {
        sh = rs[i] + ys;
        ry[i] = (int32_t)(ry[i] + sb_asr64(phi[i] * yv + (INT64_C(1) << (sh - 1)), sh));
        for (j = i; j < SB_EST_REGRESSORS; j++) {
            sh = rs[i] + rs[j];
            rr[t] = (int32_t)(rr[t] + sb_asr64(phi[i] * phi[j] + (INT64_C(1) << (sh - 1)), sh));
            t++;
        }
    }
}

/* Rescale the axle's int32 normal equations by whole bits (DamperEstimator._renormalise). */
static inline void sb_est_renormalise(sb_est_t *e, int ax) {
    int32_t *rr = e->rr_s32[ax];
    int32_t *ry = e->ry_s32[ax];
    uint8_t *rs = e->rs_u8[ax];
    uint8_t *sat = &e->sat[ax * 2];
    int d[SB_EST_REGRESSORS];
    int i, j, t = 0, b, m = 0, ys, dy = 0;
    for (i = 0; i < SB_EST_REGRESSORS; i++) {
        d[i] = 0;
        b = sb_bitlen_u64((uint64_t)(int64_t)rr[t]);
        if (b > SB_EST_NE_DIAG_BITS) {
            d[i] = (b - SB_EST_NE_DIAG_BITS + 1) >> 1;
        } else if (b <= SB_EST_NE_DIAG_BITS - 2) {
            d[i] = -((SB_EST_NE_DIAG_BITS - b) >> 1);
            if (rs[i] + d[i] < SB_EST_NE_SHIFT_MIN) d[i] = SB_EST_NE_SHIFT_MIN - rs[i];
        }
        t += SB_EST_REGRESSORS - i;
    }
    for (i = 0; i < SB_EST_REGRESSORS; i++) {
        int64_t v = ry[i];
        b = sb_bitlen_u64((uint64_t)(v < 0 ? -v : v)) - d[i];
        if (b > m) m = b;
    }
    ys = e->ys_u8[ax];
    if (m > SB_EST_NE_DIAG_BITS) {
        dy = m - SB_EST_NE_DIAG_BITS;
    } else if (m < SB_EST_NE_DIAG_BITS - 2) {
        dy = m - SB_EST_NE_DIAG_BITS + 1;
        if (ys + dy < SB_EST_NE_SHIFT_MIN) dy = SB_EST_NE_SHIFT_MIN - ys;
    }
    t = 0;
    for (i = 0; i < SB_EST_REGRESSORS; i++) {
        for (j = i; j < SB_EST_REGRESSORS; j++) {
            rr[t] = (int32_t)sb_shift_signed(rr[t], d[i] + d[j], sat);
            t++;
        }
        ry[i] = (int32_t)sb_shift_signed(ry[i], d[i] + dy, sat);
        rs[i] = (uint8_t)(rs[i] + d[i]);
    }
    e->ys_u8[ax] = (uint8_t)(ys + dy);
}

static inline void sb_est_forget(sb_est_t *e, const shockbench_calibration_t *cal, int ax) {
    int kf = cal->forget_shift;
    int i;
    for (i = 0; i < SB_EST_TRI; i++) {
        e->rr_s32[ax][i] = (int32_t)(e->rr_s32[ax][i] - sb_rshift_round(e->rr_s32[ax][i], kf));
    }
    for (i = 0; i < SB_EST_REGRESSORS; i++) {
        e->ry_s32[ax][i] = (int32_t)(e->ry_s32[ax][i] - sb_rshift_round(e->ry_s32[ax][i], kf));
    }
    sb_est_renormalise(e, ax);
}

/* ------------------------------------------------------------------ once per second */

static inline void sb_est_solve(sb_est_t *e, const shockbench_calibration_t *cal, int ax) {
    int cl = ax * 2;
    uint8_t *sat = &e->sat[cl];
    int64_t r64[SB_EST_TRI], y64[SB_EST_REGRESSORS], th[SB_EST_REGRESSORS];
    int ex[SB_EST_REGRESSORS];
    int n_new, i, side, c, e_r;
    sb_est_forget(e, cal, ax);
    n_new = e->n_acc[ax];
    e->n_acc[ax] = 0;
    for (side = 0; side < 2; side++) {
        int64_t f_q15;
        c = cl + side;
        f_q15 = ((int64_t)e->stop_ticks[c] * e->period_recip_q23) >> 8;
        e->stop_ticks[c] = 0;
        e->stop_frac_q15[c] = (int16_t)(e->stop_frac_q15[c]
                                        + sb_asr64(f_q15 - e->stop_frac_q15[c], 3));
    }
    for (side = 0; side < 2; side++) {
        int64_t ms;
        c = cl + side;
        ms = e->vms[c];
        e->vrel_rms_q8v[c] = sb_isqrt_u64((uint64_t)(ms > 0 ? ms : 0));
    }
    if (n_new == 0) {
        for (side = 0; side < 2; side++) {
            int64_t dm;
            c = cl + side;
            dm = (int64_t)e->ms_gate_kg[c] - cal->ms_design_kg[c];
            if (dm > 0) e->ms_gate_kg[c] = (uint16_t)(e->ms_gate_kg[c] - ((dm + 7) >> 3));
        }
        return;
    }
    if (e->valid_ticks[ax] < (uint32_t)cal->solve_period_ticks) return;
    for (i = 0; i < SB_EST_TRI; i++) r64[i] = e->rr_s32[ax][i];
    for (i = 0; i < SB_EST_REGRESSORS; i++) y64[i] = e->ry_s32[ax][i];
    e_r = sb_solve_normal_q30(r64, y64, SB_EST_REGRESSORS, cal->ridge_q30, th, ex, sat);
    for (i = 0; i < SB_EST_REGRESSORS; i++) ex[i] += e->rs_u8[ax][i];
    e_r += e->ys_u8[ax];
    for (side = 0; side < 2; side++) {
        int ix = side, idd = 2 + side;
        int64_t ratio, hq, ms_q4, ms_kg, ref, floor_kg, m_static, m_rh, hw;
        c = cl + side;
        if (th[ix] <= 0) continue;
        ratio = sb_ratio_q16(th[idd], th[ix], ex[ix] - ex[idd], &e->sat[c]);
        hq = sb_asr64(ratio * cal->health_gain_q16[c] + (INT64_C(1) << 16), 17);
        hq = hq < 0 ? 0 : (hq > 65535 ? 65535 : hq);
        ms_q4 = sb_ratio_q16(cal->ms_gain_q16[c], th[ix], 30 + ex[ix] - e_r - 28, &e->sat[c]);
        ms_kg = ms_q4 > 0 ? (ms_q4 + 8) >> 4 : 0;
        ms_kg = ms_kg < 0x7FFF ? ms_kg : 0x7FFF;
        e->ms_est_kg[c] = (uint16_t)ms_kg;
        ref = ms_kg >= cal->ms_min_kg[c] ? cal->ms_worn_ref_kg[c] : cal->ms_worn_ref_stiff_kg[c];
        floor_kg = cal->ms_floor_kg[c];
        m_static = sb_est_ride_static_load_kg(e, cal, c);
        m_rh = sb_est_ride_load_trusted(e, cal, c, m_static);
        if (m_rh) {
            floor_kg = sb_asr64(m_rh * cal->rh_floor_q15 + (1 << 14), 15);
            ref = sb_asr64(m_rh * cal->rh_ref_q15 + (1 << 14), 15);
        } else if (sb_est_rh_on_stop(e, cal, c) && ref < cal->ms_worn_ref_stiff_kg[c]) {
            ref = cal->ms_worn_ref_stiff_kg[c];
        }
        if (m_rh && e->stop_frac_q15[c] <= cal->rough_stop_frac_q15) {
            hw = sb_est_raise_share_to_load(hq, ref, ms_kg, cal->rh_ref_share_q15);
        } else {
            hw = sb_est_raise_to_load(hq, ref, ms_kg);
        }
        hq = sb_est_raise_to_load(hq, floor_kg, ms_kg);
        hq = sb_est_lower_to_load(hq, m_static, ms_kg);
        e->health_uq15[c] = (uint16_t)hq;
        if (e->n_est[c] == 0) {
            e->ms_gate_kg[c] = (uint16_t)ms_kg;
            e->h_ema_uq15[c] = (uint16_t)hq;
            e->hw_ema_uq15[c] = (uint16_t)hw;
        } else {
            int ke = cal->h_ema_shift;
            int64_t dev;
            e->ms_gate_kg[c] = (uint16_t)(e->ms_gate_kg[c]
                                          + sb_asr64(ms_kg - e->ms_gate_kg[c], 3));
            e->hw_ema_uq15[c] = (uint16_t)(e->hw_ema_uq15[c] + sb_asr64(hw - e->hw_ema_uq15[c], ke));
            e->h_ema_uq15[c] = (uint16_t)(e->h_ema_uq15[c] + sb_asr64(hq - e->h_ema_uq15[c], ke));
            dev = hq - e->h_ema_uq15[c];
            dev = dev < 0 ? -dev : dev;
            e->spread_uq15[c] = (uint16_t)(e->spread_uq15[c] + sb_asr64(dev - e->spread_uq15[c], 3));
        }
        if (e->n_est[c] < 0x7FFF) e->n_est[c]++;
        {
            int64_t vt = e->valid_ticks[ax], data_q15, sp, sp_q15;
            vt = vt < cal->conf_ticks_full ? vt : cal->conf_ticks_full;
            data_q15 = (vt * e->conf_data_q30) >> 15;
            sp = ((int64_t)e->spread_uq15[c] * e->conf_spread_q30) >> 15;
            sp_q15 = sp < 32768 ? 32768 - sp : 0;
            e->conf_halfpct[c] = (uint8_t)((data_q15 * sp_q15 * 200) >> 30);
        }
    }
}

/* The load estimate of corner c lies outside the calibrated range. */
static inline int sb_est_load_out(const sb_est_t *e, const shockbench_calibration_t *cal, int c) {
    return e->n_est[c] && (e->ms_est_kg[c] < cal->ms_stiff_min_kg[c]
                           || e->ms_est_kg[c] > cal->ms_max_kg[c]);
}

/* NO_VERDICT_LOAD for a load fault (DamperEstimator.load_implausible). */
static inline int sb_est_load_implausible(const sb_est_t *e, const shockbench_calibration_t *cal,
                                          int c) {
    int64_t m;
    if (e->state[c] != SB_NO_VERDICT_LOAD) return 0;
    m = sb_est_ride_load_kg(e, cal, c);
    if (m && m <= cal->ms_max_kg[c]) return 0;
    return sb_est_load_out(e, cal, c) || !sb_est_rh_past_load_range(e, cal, c);
}

static inline void sb_est_update_states(sb_est_t *e, const shockbench_calibration_t *cal) {
    int c, s, v;
    for (c = 0; c < SB_EST_CORNERS; c++) {
        int sf = e->stop_frac_q15[c];
        int rough = e->rough_hold[c] || sf > cal->rough_stop_frac_q15;
        int load_out = sb_est_load_out(e, cal, c);
        if (e->ticks < (uint32_t)cal->warmup_ticks) {
            s = SB_INIT;
        } else if (rough) {
            int w = cal->worn_rough_q15;
            s = (!e->rough_hold[c] && sf <= cal->rough_worn_stop_frac_q15 && !load_out
                 && e->vrel_rms_q8v[c] >= (uint32_t)cal->vrel_min_q8v
                 && e->conf_halfpct[c] >= cal->conf_min_halfpct
                 && e->h_ema_uq15[c] < w && e->hw_ema_uq15[c] < w) ? SB_WORN : SB_ROAD_TOO_ROUGH;
        } else if (load_out) {
            s = SB_NO_VERDICT_LOAD;
        } else if (e->vrel_rms_q8v[c] < (uint32_t)cal->vrel_min_q8v) {
            s = SB_NOT_ENOUGH_EXCITATION;
        } else if (e->conf_halfpct[c] < cal->conf_min_halfpct) {
            s = SB_LEARNING;
        } else {
            int h = e->h_ema_uq15[c];
            v = e->verdict[c];
            if (h < cal->worn_q15 && e->hw_ema_uq15[c] < cal->worn_q15) {
                v = SB_WORN;
            } else if (h > cal->ok_q15) {
                v = SB_OK;
            } else if (v != SB_OK && v != SB_WORN) {
                v = SB_OK;
            } else if (v == SB_WORN && e->hw_ema_uq15[c] > cal->ok_q15) {
                v = SB_OK;
            }
            e->verdict[c] = (uint8_t)v;
            s = v;
            if (v != SB_WORN && (e->ms_est_kg[c] < cal->ms_min_kg[c]
                                 || sb_est_rh_past_load_range(e, cal, c))) {
                s = SB_NO_VERDICT_LOAD;
            }
        }
        e->state[c] = (uint8_t)s;
    }
}

/* ------------------------------------------------------------------ per tick */

/* One 200 Hz tick: int16 body and wheel counts (Q4.11 g), ok (the sample arrived intact),
 * ride heights s12 (0.05 mm) where ride_fresh. Any of ride_s12 / ride_fresh may be 0. */
static inline void sb_est_step(sb_est_t *e, const shockbench_calibration_t *cal,
                               const int16_t *body_q4_11, const int16_t *wheel_q4_11,
                               const uint8_t *ok, const int16_t *ride_s12,
                               const uint8_t *ride_fresh) {
    int k = cal->bp_shift, ins = cal->in_shift, vk, c, ax, i;
    int32_t half = INT32_C(1) << (k - 1);
    int64_t vhalf;
    int32_t hinge[2];
    int gate[SB_EST_CORNERS] = {0, 0, 0, 0}, stop[SB_EST_CORNERS] = {0, 0, 0, 0};
    int64_t xr[SB_EST_CORNERS], dr[SB_EST_CORNERS], fr[SB_EST_CORNERS], ar[SB_EST_CORNERS];
    const int32_t clipw = cal->wheel_clip_raw, clipb = cal->body_clip_raw;
    const int32_t flatc = cal->flat_clip_min_raw;
    e->ticks++;
    if (e->vshift < cal->vel_shift_final && SB_CAL_IS_MULTIPLE(e->ticks, cal, vel_gear_ticks)) {
        e->vshift++;
        for (c = 0; c < SB_EST_CORNERS; c++) {
            if (e->vdc[c] > INT64_MAX / 2 || e->vdc[c] < INT64_MIN / 2) {
                e->vdc[c] = e->vdc[c] > 0 ? INT64_MAX : INT64_MIN;
                sb_hit(&e->sat[c]);
            } else {
                e->vdc[c] *= 2;
            }
        }
    }
    vk = e->vshift;
    vhalf = INT64_C(1) << (vk - 1);
    for (ax = 0; ax < 2; ax++) {
        int64_t hin = sb_est_hinge_raw(e, cal, 2 * ax) + sb_est_hinge_raw(e, cal, 2 * ax + 1);
        hinge[ax] = sb_est_biquad(
            &e->lp_h[ax], sb_hp1_cascade(e->bp_h[ax], 4, (int32_t)(hin * cal->rh_hinge_q8x_per_raw),
                                         k, half, &e->sat[2 * ax]), cal, &e->sat[2 * ax]);
    }
    for (c = 0; c < SB_EST_CORNERS; c++) {
        uint8_t *sat = &e->sat[c];
        int32_t b = body_q4_11[c], w = wheel_q4_11[c];
        int32_t *st = e->xc[c];
        int flat;
        int64_t a, y1, y2, i1, i2, dcacc, ahp, v, ms, stat, rbp_in, fv, d;
        int32_t x0, x1, x2, rbp, fbp;
        if (!ok[c]) gate[c] = 1;
        flat = ok[c] && ((w == e->prev_wheel_q4_11[c] && (w >= flatc || w <= -flatc))
                         || (b == e->prev_body_q4_11[c] && (b >= flatc || b <= -flatc)));
        e->prev_body_q4_11[c] = (int16_t)b;
        e->prev_wheel_q4_11[c] = (int16_t)w;
        if (w >= clipw || w <= -clipw || b >= clipb || b <= -clipb || flat) {
            gate[c] = 1;
            e->rough_hold[c] = (uint16_t)cal->rough_ticks_hold;
        } else if (e->rough_hold[c]) {
            e->rough_hold[c]--;
        }
        a = sb_est_shl((int64_t)w - b, ins);
        /* exact chain X = LP HP1 HP1 I I a_rel */
        y1 = st[0] - sb_asr64((int64_t)st[0] + half, k) + a - st[1];
        st[1] = (int32_t)a;
        y2 = st[2] - sb_asr64((int64_t)st[2] + half, k) + y1 - st[3];
        i1 = st[4] - sb_asr64((int64_t)st[4] + half, k) + y2;
        i2 = st[5] - sb_asr64((int64_t)st[5] + half, k) + i1;
        if (y1 > INT32_MAX || y1 < INT32_MIN || y2 > INT32_MAX || y2 < INT32_MIN
            || i1 > INT32_MAX || i1 < INT32_MIN || i2 > INT32_MAX || i2 < INT32_MIN) {
            y1 = sb_ssat(y1, 32, sat);
            y2 = sb_ssat(y2, 32, sat);
            i1 = sb_ssat(i1, 32, sat);
            i2 = sb_ssat(i2, 32, sat);
        }
        /* y1 never clips (|a| < 2^25 and a first-order high-pass at most doubles it), so
         * storing it as xp2 after the check is the Python's store before it */
        st[3] = (int32_t)y1;
        st[0] = (int32_t)y1;
        st[2] = (int32_t)y2;
        st[4] = (int32_t)i1;
        st[5] = (int32_t)i2;
        x0 = sb_est_biquad(&e->lp_x[c], i2, cal, sat);
        x1 = e->xh[c][0];
        x2 = e->xh[c][1];
        e->xh[c][1] = x1;
        e->xh[c][0] = x0;
        xr[c] = x1;
        ar[c] = (int64_t)x0 - 2 * (int64_t)x1 + x2;
        /* velocity estimate: double high-pass, trapezoidal integration */
        dcacc = e->vdc[c];
        dcacc = dcacc + a - sb_asr64(dcacc + vhalf, vk);
        e->vdc[c] = dcacc;
        ahp = a - sb_asr64(dcacc + vhalf, vk);
        v = e->vhat_q8v[c];
        v = v - sb_asr64(v + vhalf, vk) + sb_asr64(ahp + e->vhp_prev[c], 1);
        e->vhp_prev[c] = (int32_t)ahp;
        v = sb_est_q31(v, sat);
        e->vhat_q8v[c] = (int32_t)v;
        ms = e->vms[c];
        e->vms[c] = ms + sb_asr64(v * v - ms, cal->vrel_rms_shift);
        if (ride_fresh && ride_fresh[c] && ride_s12) {
            e->rh_held_s16[c] = ride_s12[c];
            if (e->vrel_rms_q8v[c] >= (uint32_t)cal->vrel_min_q8v) sb_est_ride(e, cal, c, ride_s12[c]);
        }
        /* stop proximity: dynamic compression plus the static shift from the load */
        stat = 0;
        if (e->n_est[c] >= cal->load_gate_min_est) {
            int64_t dm = (int64_t)e->ms_gate_kg[c] - cal->ms_design_kg[c];
            if (dm > 0) stat = dm * cal->travel_per_kg_q8x[c];
        }
        if (x0 + stat > (int64_t)cal->stop_gate_travel_q8x[c] - cal->stop_margin_q8x) {
            stop[c] = 1;
            e->stop_ticks[c]++;
        }
        /* remainder R(v) and friction sign, each through L */
        rbp_in = sb_est_remainder(cal, v);
        rbp = sb_est_biquad(&e->lp_r[c], sb_hp1_cascade(e->bp_r[c], 4, (int32_t)rbp_in, k, half,
                                                        sat), cal, sat);
        fv = sb_asr64(v * cal->fric_gain_q16, 16);
        if (fv > 16384) fv = 16384;
        else if (fv < -16384) fv = -16384;
        fbp = sb_est_biquad(&e->lp_f[c], sb_hp1_cascade(e->bp_f[c], 4, (int32_t)fv, k, half, sat),
                            cal, sat);
        d = sb_est_q31(sb_asr64((int64_t)x0 - x2, 1) + rbp, sat);
        dr[c] = sb_est_bush(&e->bush_s32[c][0], (int32_t)d, cal, sat);
        fr[c] = sb_est_bush(&e->bush_s32[c][2], fbp, cal, sat);
    }
    for (ax = 0; ax < 2; ax++) {
        int cl = 2 * ax, cr = 2 * ax + 1, ol = 2 - 2 * ax, orr = 3 - 2 * ax;
        int sx = cal->reg_shift_x, sd = cal->reg_shift_d, sf = cal->reg_shift_f;
        int sa = cal->reg_shift_a;
        int64_t lim = cal->reg_limit;
        int64_t yb = sb_asr64(sb_est_shl((int64_t)body_q4_11[cl] + body_q4_11[cr], ins), 1);
        int64_t yv = sb_est_biquad(&e->lp_y[ax], sb_hp1_cascade(e->bp_y[ax], 4, (int32_t)yb, k,
                                                                half, &e->sat[cl]),
                                   cal, &e->sat[cl]);
        if (gate[cl] || gate[cr]) {
            if (e->holdoff[ax] < cal->holdoff_ticks) e->holdoff[ax] = (uint16_t)cal->holdoff_ticks;
        } else if (stop[cl] || stop[cr]) {
            if (e->holdoff[ax] < cal->stop_holdoff_ticks) {
                e->holdoff[ax] = (uint16_t)cal->stop_holdoff_ticks;
            }
        }
        if (e->holdoff[ax] > 0) {
            e->holdoff[ax]--;
        } else {
            int64_t phi[SB_EST_REGRESSORS];
            int64_t cpl = sb_asr64(xr[ol] + xr[orr], sx + 1)
                          + sb_asr64(sb_asr64(dr[ol] + dr[orr], sd + 1) * cal->cpl_d_gain_q16[ax],
                                     16);
            phi[0] = sb_asr64(xr[cl], sx);
            phi[1] = sb_asr64(xr[cr], sx);
            phi[2] = sb_asr64(dr[cl], sd);
            phi[3] = sb_asr64(dr[cr], sd);
            phi[4] = sb_asr64(fr[cl], sf);
            phi[5] = sb_asr64(fr[cr], sf);
            phi[6] = sb_asr64(ar[cl], sa);
            phi[7] = sb_asr64(ar[cr], sa);
            phi[8] = cpl;
            phi[9] = sb_asr64(hinge[ax], sx);
            for (i = 0; i < SB_EST_REGRESSORS; i++) {
                if (phi[i] > lim || phi[i] < -lim) {
                    phi[i] = phi[i] > 0 ? lim : -lim;
                    sb_hit(&e->sat[cl]);
                }
            }
            if (yv > lim || yv < -lim) {
                yv = yv > 0 ? lim : -lim;
                sb_hit(&e->sat[cl]);
            }
            sb_est_accumulate(e, ax, phi, yv);
            e->n_acc[ax]++;
            if (e->valid_ticks[ax] < 0x7FFFFFFFu) e->valid_ticks[ax]++;
        }
        /* ticks % solve_period_ticks == phase (axle 0 at 0, axle 1 half a period later) */
        uint32_t phase = (uint32_t)(ax * (cal->solve_period_ticks >> 1));
        if (e->ticks >= phase && SB_CAL_IS_MULTIPLE(e->ticks - phase, cal, solve_period_ticks)) {
            sb_est_solve(e, cal, ax);
        }
    }
    sb_est_update_states(e, cal);
}

/* ------------------------------------------------------------------ outputs */

/* VREL_RMS signal raw value (1/64 mm/s), saturated to 16 bits. */
static inline uint16_t sb_est_vrel_rms_raw(const sb_est_t *e, const shockbench_calibration_t *cal,
                                           int c) {
    uint64_t v = ((uint64_t)e->vrel_rms_q8v[c] * (uint64_t)cal->vrel_out_gain_q16) >> 16;
    return (uint16_t)(v < 0xFFFF ? v : 0xFFFF);
}

/* HEALTH signal: the smoothed estimate (Q1.15 unsigned, 0 before the first solve). */
static inline uint16_t sb_est_reported_health_q15(const sb_est_t *e, int c) {
    return e->h_ema_uq15[c];
}

#endif /* SHOCKBENCH_ESTIMATOR_H */
