/* Shockbench ECU core in C99: ecu/core/pipeline.py's EcuCore, with the accelerometer
 * plausibility monitors (ecu/core/plausibility.py), the ride-height plausibility monitor
 * (ecu/core/ride_monitor.py) and the freeze frames (ecu/core/freeze_frame.py) around the
 * estimator (shockbench_estimator.h) and the event memory (shockbench_dtc.h), output for
 * output and state for state the same as the Python (tests/test_c_core.py, built with
 * -fsanitize=undefined).
 *
 * Use: include stdint.h, the calibration header (`shockbench calibrate --c-header`), then
 * this header. sb_core_init once (a fresh event memory), or sb_core_init_restored (the
 * event memory and freeze frames read back as the two structs, unchecked: persisting them
 * is the caller's), or sb_core_init_from_words (the words the Python ECU stores, checked
 * value by value; sb_nvm_store_words writes them), then sb_core_step once per 200 Hz tick, and
 * sb_core_start_operation_cycle / sb_core_clear_dtcs where EcuCore's are called. No
 * allocation, no floating point, no division instruction; bounded work per tick.
 */
#ifndef SHOCKBENCH_CORE_H
#define SHOCKBENCH_CORE_H

#include <stdint.h>

#include "shockbench_dtc.h"
#include "shockbench_estimator.h"
#include "shockbench_fixmath.h"

/* ------------------------------------------------------------ accelerometer plausibility */

#define SB_ONE_G_Q4_11 2048

/* ecu.core.plausibility.PlausibilityParams (its defaults: sb_plaus_default_params). */
typedef struct {
    int32_t lost_ticks, e2e_window_ticks, e2e_max_invalid, stuck_ticks, sat_level_q4_11;
    int32_t level_window_log2, level_tol_q4_11, clip_min_q4_11, level_max_clipped_log2;
} sb_plaus_params_t;

static inline sb_plaus_params_t sb_plaus_default_params(void) {
    sb_plaus_params_t p = {20, 200, 20, 100, 32767, 11, 512, 8191, 6};
    return p;
}

typedef struct {
    int32_t level_sum_s32; /* 2^n int16 samples, n <= 16: within int32 */
    uint32_t level_count_u32;
    int16_t last_raw_s16;
    uint16_t run_u16;
    uint16_t level_clipped_u16;
} sb_channel_mon_t;

typedef struct {
    sb_channel_mon_t body, wheel;
    uint16_t missing_u16, e2e_ticks_u16, e2e_invalid_u16;
} sb_corner_mon_t;

static inline void sb_channel_update_run(sb_channel_mon_t *ch, int16_t raw) {
    if (raw == ch->last_raw_s16) {
        if (ch->run_u16 < 0xFFFF) ch->run_u16++;
    } else {
        ch->run_u16 = 0;
        ch->last_raw_s16 = raw;
    }
}

static inline int sb_channel_stuck(const sb_channel_mon_t *ch, const sb_plaus_params_t *p) {
    return (int32_t)ch->run_u16 + 1 >= p->stuck_ticks;
}

static inline uint8_t sb_channel_saturated(int16_t raw, const sb_plaus_params_t *p) {
    return raw >= p->sat_level_q4_11 || raw <= -p->sat_level_q4_11 ? SB_PREFAILED : SB_PREPASSED;
}

static inline uint8_t sb_channel_level(sb_channel_mon_t *ch, int16_t raw,
                                       const sb_plaus_params_t *p) {
    int32_t mag = raw < 0 ? -(int32_t)raw : raw;
    int n = p->level_window_log2, too_clipped;
    int64_t mean_q4_11, dev;
    ch->level_sum_s32 += raw;
    ch->level_count_u32++;
    if ((mag >= p->sat_level_q4_11 || (ch->run_u16 > 0 && mag >= p->clip_min_q4_11))
        && ch->level_clipped_u16 < 0xFFFF) {
        ch->level_clipped_u16++;
    }
    if (ch->level_count_u32 < (UINT32_C(1) << n)) return SB_NOT_COMPLETE;
    mean_q4_11 = sb_rshift_round(ch->level_sum_s32, n);
    too_clipped = ch->level_clipped_u16 > (INT32_C(1) << (n - p->level_max_clipped_log2));
    ch->level_sum_s32 = 0;
    ch->level_count_u32 = 0;
    ch->level_clipped_u16 = 0;
    if (too_clipped) return SB_NOT_COMPLETE;
    dev = mean_q4_11 - SB_ONE_G_Q4_11;
    if (dev < 0) dev = -dev;
    return dev > p->level_tol_q4_11 ? SB_PREFAILED : SB_PREPASSED;
}

static inline uint8_t sb_stuck_result(const sb_channel_mon_t *ch, int moving,
                                      const sb_plaus_params_t *p) {
    if (!sb_channel_stuck(ch, p)) return SB_PREPASSED;
    return moving > 0 ? SB_PREFAILED : SB_NOT_COMPLETE;
}

/* PlausibilityBank.step: out[c] = (lost, E2E, body stuck, saturated, level, wheel stuck,
 * saturated, level), SB_SENSOR_KINDS order. */
static inline void sb_plaus_step(sb_corner_mon_t mon[SB_EST_CORNERS], const sb_plaus_params_t *p,
                                 const int16_t *body, const int16_t *wheel, const uint8_t *ok,
                                 uint8_t out[SB_EST_CORNERS][SB_N_SENSOR_KINDS]) {
    int c, k, moving = 0;
    for (c = 0; c < SB_EST_CORNERS; c++) {
        if (ok[c]) {
            sb_channel_update_run(&mon[c].body, body[c]);
            sb_channel_update_run(&mon[c].wheel, wheel[c]);
        }
    }
    for (c = 0; c < SB_EST_CORNERS; c++) {
        if (ok[c]) {
            moving += (sb_channel_stuck(&mon[c].body, p) ? 0 : 1)
                      + (sb_channel_stuck(&mon[c].wheel, p) ? 0 : 1);
        }
    }
    for (c = 0; c < SB_EST_CORNERS; c++) {
        sb_corner_mon_t *cm = &mon[c];
        uint8_t lost, e2e = SB_NOT_COMPLETE;
        if (ok[c]) {
            cm->missing_u16 = 0;
            lost = SB_PREPASSED;
        } else {
            if (cm->missing_u16 < 0xFFFF) cm->missing_u16++;
            lost = cm->missing_u16 >= p->lost_ticks ? SB_PREFAILED : SB_NOT_COMPLETE;
        }
        cm->e2e_ticks_u16++;
        if (!ok[c]) cm->e2e_invalid_u16++;
        if (cm->e2e_ticks_u16 >= p->e2e_window_ticks) {
            if (cm->e2e_invalid_u16 < cm->e2e_ticks_u16) {
                e2e = cm->e2e_invalid_u16 > p->e2e_max_invalid ? SB_PREFAILED : SB_PREPASSED;
            }
            cm->e2e_ticks_u16 = 0;
            cm->e2e_invalid_u16 = 0;
        }
        out[c][0] = lost;
        out[c][1] = e2e;
        if (!ok[c]) {
            for (k = 2; k < SB_N_SENSOR_KINDS; k++) out[c][k] = SB_NOT_COMPLETE;
            continue;
        }
        out[c][2] = sb_stuck_result(&cm->body, moving, p);
        out[c][3] = sb_channel_saturated(body[c], p);
        out[c][4] = sb_channel_level(&cm->body, body[c], p);
        out[c][5] = sb_stuck_result(&cm->wheel, moving, p);
        out[c][6] = sb_channel_saturated(wheel[c], p);
        out[c][7] = sb_channel_level(&cm->wheel, wheel[c], p);
    }
}

/* ------------------------------------------------------------ ride-height plausibility */

#define SB_RIDE_UNTESTED 0
#define SB_RIDE_PASSED 1
#define SB_RIDE_FAILED 2
#define SB_RIDE_X_SHIFT 9
#define SB_RIDE_X_PER_RAW_Q8 106925
#define SB_RIDE_CHAIN_SHIFT 8
#define SB_RIDE_G2_Q16 ((INT64_C(106925) * 106925) >> (2 * SB_RIDE_X_SHIFT))
#define SB_RIDE_SUM_BITS 23

/* ecu.core.ride_monitor.RideMonitorParams (defaults: sb_ride_default_params). */
typedef struct {
    int32_t hp_shift, lp_shift, window_log2, warmup_ticks, fresh_max_age_ticks;
    int32_t x_min_rms_raw, rho_min_q8, power_lo_q8, power_hi_q8;
} sb_ride_params_t;

static inline sb_ride_params_t sb_ride_default_params(void) {
    sb_ride_params_t p = {5, 3, 10, 1000, 8, 2, 179, 102, 640};
    return p;
}

typedef struct {
    int64_t sxx_s64[SB_EST_CORNERS], srr_s64[SB_EST_CORNERS], sxr_s64[SB_EST_CORNERS];
    int32_t x_s32[SB_EST_CORNERS][7]; /* a[-1] y1 y2, i1 i2, lp1 lp2 */
    int32_t r_s32[SB_EST_CORNERS][7]; /* r[-1] y1 y2 y3 y4, lp1 lp2 */
    int16_t held_s16[SB_EST_CORNERS];
    uint16_t ticks_u16;
    uint16_t n_u16[SB_EST_CORNERS];
    uint8_t age_u8[SB_EST_CORNERS];
    uint8_t verdict_u8[SB_EST_CORNERS];
    uint8_t sat;
} sb_ride_mon_t;

static inline void sb_ride_init(sb_ride_mon_t *m) {
    int i;
    sb_zero_bytes(m, sizeof *m);
    for (i = 0; i < SB_EST_CORNERS; i++) m->age_u8[i] = 255;
}

static inline int32_t sb_ride_lp(int32_t *st, int i, int64_t x, int m, int64_t mhalf) {
    int64_t y = st[i] + sb_asr64(x - st[i] + mhalf, m);
    st[i] = (int32_t)y;
    return (int32_t)y;
}

static inline uint8_t sb_ride_judge(sb_ride_mon_t *m, const sb_ride_params_t *p, int c) {
    int64_t sxx = m->sxx_s64[c], srr = m->srr_s64[c], sxr = m->sxr_s64[c], top, pr;
    int64_t rho2 = (int64_t)p->rho_min_q8 * p->rho_min_q8;
    int good;
    m->n_u16[c] = 0;
    m->sxx_s64[c] = m->srr_s64[c] = m->sxr_s64[c] = 0;
    if (sb_asr64(sxx, p->window_log2) < (int64_t)p->x_min_rms_raw * p->x_min_rms_raw) {
        return SB_NOT_COMPLETE;
    }
    top = sxx > srr ? sxx : srr;
    while (top >= (INT64_C(1) << SB_RIDE_SUM_BITS)) {
        top >>= 1;
        sxx >>= 1;
        srr >>= 1;
        sxr = sb_asr64(sxr, 1);
    }
    pr = srr * SB_RIDE_G2_Q16;
    good = sxr > 0 && sxr * sxr * 65536 >= rho2 * sxx * srr
           && pr * 256 >= p->power_lo_q8 * (sxx * 65536)
           && pr * 256 <= p->power_hi_q8 * (sxx * 65536);
    m->verdict_u8[c] = good ? SB_RIDE_PASSED : SB_RIDE_FAILED;
    return good ? SB_PREPASSED : SB_PREFAILED;
}

/* RideMonitor.step: a report per corner into out[] (a verdict at window ends). */
static inline void sb_ride_step(sb_ride_mon_t *m, const sb_ride_params_t *p,
                                const int16_t *body, const int16_t *wheel, const uint8_t *ok,
                                const int16_t *ride_s12, const uint8_t *ride_fresh,
                                const uint8_t *usable, uint8_t out[SB_EST_CORNERS]) {
    int k = p->hp_shift, mm = p->lp_shift, c, warm;
    int32_t half = INT32_C(1) << (k - 1);
    int64_t mhalf = INT64_C(1) << (mm - 1);
    if (m->ticks_u16 < p->warmup_ticks) m->ticks_u16++;
    warm = m->ticks_u16 >= p->warmup_ticks;
    for (c = 0; c < SB_EST_CORNERS; c++) {
        int32_t *st = m->x_s32[c], *rs = m->r_s32[c];
        int64_t y2, i1, i2, x, r, xs;
        out[c] = SB_NOT_COMPLETE;
        if (ride_fresh[c]) {
            m->held_s16[c] = ride_s12[c];
            m->age_u8[c] = 0;
        } else if (m->age_u8[c] < 255) {
            m->age_u8[c]++;
        }
        y2 = sb_hp1_cascade(st, 2, (int32_t)(((int32_t)wheel[c] - body[c]) * 256), k, half,
                            &m->sat);
        i1 = st[3] - sb_asr64((int64_t)st[3] + half, k) + y2;
        i2 = st[4] - sb_asr64((int64_t)st[4] + half, k) + i1;
        if (i1 > INT32_MAX || i1 < INT32_MIN || i2 > INT32_MAX || i2 < INT32_MIN) {
            i1 = sb_ssat(i1, 32, &m->sat);
            i2 = sb_ssat(i2, 32, &m->sat);
        }
        st[3] = (int32_t)i1;
        st[4] = (int32_t)i2;
        x = sb_ride_lp(st, 6, sb_ride_lp(st, 5, i2, mm, mhalf), mm, mhalf);
        r = sb_hp1_cascade(rs, 4, (int32_t)m->held_s16[c] * 256, k, half, &m->sat);
        r = sb_asr64(sb_ride_lp(rs, 6, sb_ride_lp(rs, 5, r, mm, mhalf), mm, mhalf),
                     SB_RIDE_CHAIN_SHIFT);
        if (!(warm && ok[c] && usable[c] && m->age_u8[c] <= p->fresh_max_age_ticks)) continue;
        xs = sb_asr64(x, SB_RIDE_X_SHIFT + SB_RIDE_CHAIN_SHIFT);
        m->sxx_s64[c] += xs * xs;
        m->srr_s64[c] += r * r;
        m->sxr_s64[c] += xs * r;
        m->n_u16[c]++;
        if (m->n_u16[c] >= (1u << p->window_log2)) out[c] = sb_ride_judge(m, p, c);
    }
}

/* ------------------------------------------------------------ freeze frames */

#define SB_FF_FIRST 0x01
#define SB_FF_LATEST 0x02

/* One snapshot record: ecu.core.freeze_frame.RECORD_FIELDS and a present flag, ordered by
 * word size (28 bytes, no padding). */
typedef struct {
    uint32_t tick_u32;
    int32_t speed_q9_7; /* -1 unknown or stale */
    uint16_t cycle_u16;
    uint16_t health_u16;
    uint16_t vrel_rms_u16;
    uint16_t load_kg_u16;
    uint16_t ride_load_kg_u16;
    uint16_t near_stop_u16;
    int16_t body_q4_11;
    int16_t wheel_q4_11;
    int16_t ride_s12;
    uint8_t present;
    uint8_t state_u8;
    uint8_t confidence_u8;
    uint8_t ride_trusted_u8;
} sb_ff_record_t;

typedef struct {
    sb_ff_record_t first[SB_N_DTC], latest[SB_N_DTC];
    uint32_t tick_u32;
    uint16_t cycle_u16;
    uint8_t occurrences_u8[SB_N_DTC];
} sb_ff_t;

static inline void sb_ff_start_operation_cycle(sb_ff_t *f) {
    if (f->cycle_u16 < 0xFFFF) f->cycle_u16++;
    f->tick_u32 = 0;
}

static inline void sb_ff_clear(sb_ff_t *f, int index) {
    int i = index < 0 ? 0 : index, end = index < 0 ? SB_N_DTC : index + 1;
    for (; i < end; i++) {
        f->first[i].present = 0;
        f->latest[i].present = 0;
        f->occurrences_u8[i] = 0;
    }
    if (index < 0) f->cycle_u16 = 0;
}

/* ------------------------------------------------------------ non-volatile memory words */


/* The Python ECU's non-volatile memory as words (`EcuCore.dtc_snapshot()`, what
 * `shockbench ecu` stores): the event memory's 223 words (version 1, 44 DTCs, ignition,
 * then per DTC status, debounce counter, failed, healing and aging cycles), then the freeze
 * frames' 1367 words (version 1, 44 DTCs, operation cycles since the clear, then per DTC
 * the occurrence counter and two records, each a present flag and the 14 fields), as
 * int64 words (a record's tick is a u32). A firmware may keep these words in its
 * non-volatile memory (with its own CRC and atomic write) or the two structs. */
#define SB_NVM_DTC_WORDS (3 + 5 * SB_N_DTC)
#define SB_NVM_FF_RECORD_WORDS 15
#define SB_NVM_FF_WORDS (3 + SB_N_DTC * (1 + 2 * SB_NVM_FF_RECORD_WORDS))
#define SB_NVM_WORDS (SB_NVM_DTC_WORDS + SB_NVM_FF_WORDS)

/* Load `n` words (SB_NVM_DTC_WORDS: an event memory stored before the freeze frames
 * existed, or SB_NVM_WORDS) into the two structs, every value checked as the Python's
 * restore checks it. Returns 0, or the (1-based) index of the first word refused, or -1 for
 * a wrong length; on a refusal the structs are left as they were. */
static inline long sb_nvm_load_words(const int64_t *w, long n, const sb_dtc_config_t *cfg,
                                     sb_dtc_t *dtc, sb_ff_t *ff) {
    sb_dtc_t d = *dtc;
    sb_ff_t f;
    long i, k, pos;
    if (n != SB_NVM_DTC_WORDS && n != SB_NVM_WORDS) return -1;
    if (w[0] != 1) return 1;
    if (w[1] != SB_N_DTC) return 2;
    if (w[2] != 0 && w[2] != 1) return 3;
    for (i = 0; i < SB_N_DTC; i++) {
        const sb_debounce_t *deb = &cfg->debounce[SB_DTC_KIND_OF(i)];
        const int64_t *e = w + 3 + 5 * i;
        if (e[0] < 0 || e[0] > 255) return 3 + 5 * i + 1;
        if (e[1] < deb->pass_threshold || e[1] > deb->fail_threshold) return 3 + 5 * i + 2;
        for (k = 2; k < 5; k++) if (e[k] < 0 || e[k] > 255) return 3 + 5 * i + k + 1;
        d.status_u8[i] = (uint8_t)e[0];
        d.debounce_s16[i] = (int16_t)e[1];
        d.failed_cycles_u8[i] = (uint8_t)e[2];
        d.healing_cycles_u8[i] = (uint8_t)e[3];
        d.aging_cycles_u8[i] = (uint8_t)e[4];
    }
    d.ignition_on = (uint8_t)w[2];
    sb_zero_bytes(&f, sizeof f);
    if (n == SB_NVM_WORDS) {
        /* (lowest, highest) of each record field, RECORD_FIELDS order */
        static const int64_t lim[14][2] = {
            {0, 65535}, {0, UINT32_MAX}, {-1, 65535}, {0, 255}, {0, 65535}, {0, 255},
            {0, 65535}, {0, 65535}, {0, 65535}, {0, 65535}, {0, 1}, {-32768, 32767},
            {-32768, 32767}, {-2048, 2047}};
        const int64_t *v = w + SB_NVM_DTC_WORDS;
        long base = SB_NVM_DTC_WORDS;
        if (v[0] != 1) return base + 1;
        if (v[1] != SB_N_DTC) return base + 2;
        if (v[2] < 0 || v[2] > 65535) return base + 3;
        f.cycle_u16 = (uint16_t)v[2];
        pos = 3;
        for (i = 0; i < SB_N_DTC; i++) {
            int present[2];
            int64_t occ = v[pos];
            if (occ < 0 || occ > 255) return base + pos + 1;
            for (k = 0; k < 2; k++) {
                const int64_t *r = v + pos + 1 + k * SB_NVM_FF_RECORD_WORDS;
                sb_ff_record_t *rec = k == 0 ? &f.first[i] : &f.latest[i];
                int j;
                if (r[0] != 0 && r[0] != 1) return base + (r - v) + 1;
                present[k] = (int)r[0];
                if (!present[k]) continue;
                for (j = 0; j < 14; j++) {
                    if (r[1 + j] < lim[j][0] || r[1 + j] > lim[j][1]) return base + (r - v) + 2 + j;
                }
                rec->present = 1;
                rec->cycle_u16 = (uint16_t)r[1];
                rec->tick_u32 = (uint32_t)r[2];
                rec->speed_q9_7 = (int32_t)r[3];
                rec->state_u8 = (uint8_t)r[4];
                rec->health_u16 = (uint16_t)r[5];
                rec->confidence_u8 = (uint8_t)r[6];
                rec->vrel_rms_u16 = (uint16_t)r[7];
                rec->load_kg_u16 = (uint16_t)r[8];
                rec->ride_load_kg_u16 = (uint16_t)r[9];
                rec->near_stop_u16 = (uint16_t)r[10];
                rec->ride_trusted_u8 = (uint8_t)r[11];
                rec->body_q4_11 = (int16_t)r[12];
                rec->wheel_q4_11 = (int16_t)r[13];
                rec->ride_s12 = (int16_t)r[14];
            }
            if (present[0] != present[1] || present[0] != (occ != 0)) return base + pos + 1;
            f.occurrences_u8[i] = (uint8_t)occ;
            pos += 1 + 2 * SB_NVM_FF_RECORD_WORDS;
        }
    }
    *dtc = d;
    *ff = f;
    return 0;
}

/* The words `EcuCore.dtc_snapshot()` gives for this event memory and these freeze frames
 * (SB_NVM_WORDS of them). */
static inline void sb_nvm_store_words(const sb_dtc_t *dtc, const sb_ff_t *ff, int64_t *w) {
    long i, k, pos;
    w[0] = 1;
    w[1] = SB_N_DTC;
    w[2] = dtc->ignition_on ? 1 : 0;
    for (i = 0; i < SB_N_DTC; i++) {
        int64_t *e = w + 3 + 5 * i;
        e[0] = dtc->status_u8[i];
        e[1] = dtc->debounce_s16[i];
        e[2] = dtc->failed_cycles_u8[i];
        e[3] = dtc->healing_cycles_u8[i];
        e[4] = dtc->aging_cycles_u8[i];
    }
    w += SB_NVM_DTC_WORDS;
    w[0] = 1;
    w[1] = SB_N_DTC;
    w[2] = ff->cycle_u16;
    pos = 3;
    for (i = 0; i < SB_N_DTC; i++) {
        w[pos] = ff->occurrences_u8[i];
        for (k = 0; k < 2; k++) {
            const sb_ff_record_t *rec = k == 0 ? &ff->first[i] : &ff->latest[i];
            int64_t *r = w + pos + 1 + k * SB_NVM_FF_RECORD_WORDS;
            int j;
            for (j = 0; j < SB_NVM_FF_RECORD_WORDS; j++) r[j] = 0;
            if (!rec->present) continue;
            r[0] = 1;
            r[1] = rec->cycle_u16;
            r[2] = rec->tick_u32;
            r[3] = rec->speed_q9_7;
            r[4] = rec->state_u8;
            r[5] = rec->health_u16;
            r[6] = rec->confidence_u8;
            r[7] = rec->vrel_rms_u16;
            r[8] = rec->load_kg_u16;
            r[9] = rec->ride_load_kg_u16;
            r[10] = rec->near_stop_u16;
            r[11] = rec->ride_trusted_u8;
            r[12] = rec->body_q4_11;
            r[13] = rec->wheel_q4_11;
            r[14] = rec->ride_s12;
        }
        pos += 1 + 2 * SB_NVM_FF_RECORD_WORDS;
    }
}

/* ------------------------------------------------------------ the core */

typedef struct {
    uint8_t state;
    uint16_t health_q15;
    uint8_t confidence_halfpct;
    uint8_t saturation_count;
    uint16_t vrel_rms_q6_mmps;
} sb_corner_status_t;

typedef struct {
    const shockbench_calibration_t *cal;
    sb_dtc_config_t dtc_cfg;
    sb_plaus_params_t plaus_params;
    sb_ride_params_t ride_params;
    uint8_t fitted[SB_EST_CORNERS];
    uint8_t all_fitted;
    sb_est_t est;
    sb_corner_mon_t plaus[SB_EST_CORNERS];
    sb_ride_mon_t ride;
    sb_dtc_t dtc;
    sb_ff_t ff;
    int16_t last_body[SB_EST_CORNERS], last_wheel[SB_EST_CORNERS];
    /* the outputs of the latest step */
    sb_corner_status_t corners[SB_EST_CORNERS];
    uint8_t amber_lamp;
} sb_core_t;

/* A core with a fresh event memory (EcuCore(cal, fitted=...)); `fitted` 0: all four.
 * Returns sb_est_init's result (0, or negative for a calibration the C cannot run). */
static inline int sb_core_init(sb_core_t *core, const shockbench_calibration_t *cal,
                               const uint8_t *fitted) {
    int c, r;
    sb_zero_bytes(core, sizeof *core);
    core->cal = cal;
    sb_dtc_default_config(&core->dtc_cfg);
    core->plaus_params = sb_plaus_default_params();
    core->ride_params = sb_ride_default_params();
    core->all_fitted = 1;
    for (c = 0; c < SB_EST_CORNERS; c++) {
        core->fitted[c] = fitted ? (fitted[c] != 0) : 1;
        if (!core->fitted[c]) core->all_fitted = 0;
        core->last_body[c] = SB_ONE_G_Q4_11;
        core->last_wheel[c] = SB_ONE_G_Q4_11;
    }
    r = sb_est_init(&core->est, cal, core->fitted);
    for (c = 0; c < SB_EST_CORNERS; c++) core->est.ride_trusted[c] = 0;
    sb_ride_init(&core->ride);
    sb_dtc_init(&core->dtc);
    return r;
}

/* A core on a restored event memory and freeze frames (EcuCore(cal, dtc_snapshot=...)):
 * the stored operation cycle ended with the power, a new one starts. */
static inline int sb_core_init_restored(sb_core_t *core, const shockbench_calibration_t *cal,
                                        const uint8_t *fitted, const sb_dtc_t *dtc_memory,
                                        const sb_ff_t *freeze_frames) {
    int r = sb_core_init(core, cal, fitted);
    core->dtc = *dtc_memory;
    sb_dtc_power_up(&core->dtc, &core->dtc_cfg);
    if (freeze_frames) {
        core->ff = *freeze_frames;
        sb_ff_start_operation_cycle(&core->ff);
    }
    return r;
}

/* A core on the words of a stored non-volatile memory (EcuCore(cal, dtc_snapshot=words)):
 * the event memory's words alone restore with fresh freeze frames. Returns 0; or, for
 * words that sb_nvm_load_words refuses, its result (> 0, or -1 for a wrong length), with
 * the core started on a fresh memory (as `shockbench ecu` does, keeping the refused file
 * aside); or -10 + sb_est_init's result (-11, -12) for a calibration the C cannot run.
 * Not reentrant: the memory is assembled in static storage, off the stack. */
static inline long sb_core_init_from_words(sb_core_t *core, const shockbench_calibration_t *cal,
                                           const uint8_t *fitted, const int64_t *words,
                                           long n) {
    static sb_dtc_t memory;
    static sb_ff_t frames;
    long rc;
    int r = sb_core_init(core, cal, fitted);
    if (r != 0) return -10 + r;
    memory = core->dtc;
    frames = core->ff;
    rc = sb_nvm_load_words(words, n, &core->dtc_cfg, &memory, &frames);
    if (rc != 0) return rc;
    return sb_core_init_restored(core, cal, fitted, &memory,
                                 n == SB_NVM_WORDS ? &frames : 0);
}

static inline void sb_core_start_operation_cycle(sb_core_t *core) {
    sb_dtc_start_operation_cycle(&core->dtc, &core->dtc_cfg);
    sb_ff_start_operation_cycle(&core->ff);
}

/* ClearDiagnosticInformation: every DTC (index -1) or DTC `index`, freeze frames too. */
static inline void sb_core_clear_dtcs(sb_core_t *core, int index) {
    sb_dtc_clear(&core->dtc, index);
    sb_ff_clear(&core->ff, index);
}

static inline int sb_core_sensor_failing(const sb_core_t *core, int c) {
    int k;
    for (k = 1; k <= SB_N_SENSOR_KINDS; k++) {
        if (core->dtc.status_u8[k * SB_DTC_CORNERS + c] & SB_TF) return 1;
    }
    return 0;
}

static inline void sb_core_freeze_(sb_core_t *core, int index, const int16_t *body_in,
                                   const int16_t *wheel_in, int32_t speed_q9_7,
                                   const int16_t *ride_s12) {
    int c = (int)SB_DTC_CORNER_OF(index);
    const sb_corner_status_t *s = &core->corners[c];
    sb_ff_t *f = &core->ff;
    sb_ff_record_t r;
    r.present = 1;
    r.cycle_u16 = f->cycle_u16;
    r.tick_u32 = f->tick_u32;
    r.speed_q9_7 = speed_q9_7 >= 0 && speed_q9_7 <= 0xFFFF ? speed_q9_7 : -1;
    r.state_u8 = (uint8_t)sb_usat(s->state, 8, 0);
    r.health_u16 = (uint16_t)sb_usat(s->health_q15, 16, 0);
    r.confidence_u8 = (uint8_t)sb_usat(s->confidence_halfpct, 8, 0);
    r.vrel_rms_u16 = (uint16_t)sb_usat(s->vrel_rms_q6_mmps, 16, 0);
    r.load_kg_u16 = (uint16_t)sb_usat(core->est.ms_est_kg[c], 16, 0);
    r.ride_load_kg_u16 =
        (uint16_t)sb_usat(sb_est_ride_load_kg(&core->est, core->cal, c), 16, 0);
    r.near_stop_u16 = (uint16_t)sb_usat(core->est.stop_frac_q15[c], 16, 0);
    r.ride_trusted_u8 = core->est.ride_trusted[c] ? 1 : 0;
    r.body_q4_11 = body_in[c];
    r.wheel_q4_11 = wheel_in[c];
    r.ride_s12 = ride_s12[c];
    if (!f->first[index].present) f->first[index] = r;
    f->latest[index] = r;
    if (f->occurrences_u8[index] < 255) f->occurrences_u8[index]++;
}

/* One tick (EcuCore.step): raw counts, sample_ok (frame present and E2E-valid), the latest
 * VEHICLE_SPEED raw (-1 unknown), ride heights s12 where ride_fresh. The outputs are left
 * in core->corners, core->dtc.status_u8 (the DTC table's order) and core->amber_lamp. */
static inline void sb_core_step(sb_core_t *core, const int16_t *body_in, const int16_t *wheel_in,
                                const uint8_t *sample_ok, int32_t speed_q9_7,
                                const int16_t *ride_s12, const uint8_t *ride_fresh_in) {
    const shockbench_calibration_t *cal = core->cal;
    sb_est_t *est = &core->est;
    uint8_t ok[SB_EST_CORNERS], fresh[SB_EST_CORNERS], est_ok[SB_EST_CORNERS];
    uint8_t usable[SB_EST_CORNERS], ride_reports[SB_EST_CORNERS];
    uint8_t sensors[SB_EST_CORNERS][SB_N_SENSOR_KINDS];
    uint8_t damper[SB_EST_CORNERS] = {0, 0, 0, 0}, load[SB_EST_CORNERS] = {0, 0, 0, 0};
    int16_t body[SB_EST_CORNERS], wheel[SB_EST_CORNERS];
    int rises[SB_N_DTC];
    int c, k, n;
    for (c = 0; c < SB_EST_CORNERS; c++) {
        ok[c] = (uint8_t)(sample_ok[c] && core->fitted[c]);
        fresh[c] = (uint8_t)(ride_fresh_in[c] && core->fitted[c]);
        if (ok[c]) {
            core->last_body[c] = body_in[c];
            core->last_wheel[c] = wheel_in[c];
        }
        body[c] = core->last_body[c];
        wheel[c] = core->last_wheel[c];
    }
    sb_plaus_step(core->plaus, &core->plaus_params, body_in, wheel_in, ok, sensors);
    for (c = 0; c < SB_EST_CORNERS; c++) {
        if (!core->fitted[c]) {
            for (k = 0; k < SB_N_SENSOR_KINDS; k++) sensors[c][k] = SB_NOT_COMPLETE;
        }
        est_ok[c] = (uint8_t)(ok[c] || !core->fitted[c]);
        usable[c] = (uint8_t)(!est->rough_hold[c]
                              && est->vrel_rms_q8v[c] >= (uint32_t)cal->vrel_min_q8v);
    }
    /* ride-height plausibility: what the estimator may average and use */
    sb_ride_step(&core->ride, &core->ride_params, body, wheel, ok, ride_s12, fresh, usable,
                 ride_reports);
    for (c = 0; c < SB_EST_CORNERS; c++) {
        if (ride_reports[c] == SB_PREFAILED) sb_est_forget_ride(est, c);
        est->ride_trusted[c] = core->ride.verdict_u8[c] == SB_RIDE_PASSED;
        fresh[c] = (uint8_t)(fresh[c] && core->ride.verdict_u8[c] != SB_RIDE_FAILED);
    }
    sb_est_step(est, cal, body, wheel, est_ok, ride_s12, fresh);
    if (SB_CAL_IS_MULTIPLE(est->ticks, cal, solve_period_ticks)) {
        for (c = 0; c < SB_EST_CORNERS; c++) {
            if (!core->fitted[c]) continue;
            if (est->state[c] == SB_WORN) damper[c] = SB_PREFAILED;
            else if (est->state[c] == SB_OK) damper[c] = SB_PREPASSED;
            if (est->n_est[c]) {
                load[c] = sb_est_load_implausible(est, cal, c) ? SB_PREFAILED : SB_PREPASSED;
            }
        }
    }
    sb_dtc_step(&core->dtc, &core->dtc_cfg, damper, (const uint8_t(*)[SB_N_SENSOR_KINDS])sensors,
                load, ride_reports);
    for (c = 0; c < SB_EST_CORNERS; c++) {
        sb_corner_status_t *s = &core->corners[c];
        int st = est->state[c];
        if (!sb_dtc_damper_enabled(&core->dtc, &core->dtc_cfg, c) && st != SB_NO_VERDICT_LOAD
            && sb_core_sensor_failing(core, c)) {
            st = SB_SENSOR_FAULT;
        }
        s->state = (uint8_t)st;
        s->health_q15 = sb_est_reported_health_q15(est, c);
        s->confidence_halfpct = est->conf_halfpct[c];
        s->saturation_count = est->sat[c];
        s->vrel_rms_q6_mmps = sb_est_vrel_rms_raw(est, cal, c);
    }
    if (core->dtc.n_tf_rose_u8) {
        n = sb_dtc_take_tf_rises(&core->dtc, rises);
        for (k = 0; k < n; k++) {
            sb_core_freeze_(core, rises[k], body_in, wheel_in, speed_q9_7, ride_s12);
        }
    }
    if (core->ff.tick_u32 < UINT32_MAX) core->ff.tick_u32++;
    core->amber_lamp = (uint8_t)sb_dtc_amber_lamp(&core->dtc);
}

#endif /* SHOCKBENCH_CORE_H */
