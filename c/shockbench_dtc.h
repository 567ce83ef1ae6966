/* Shockbench diagnostic event memory in C99: ecu/core/dtc.py's DtcManager (ISO 14229-1 status
 * bits, AUTOSAR Dem-style counter-based debouncing, operation cycles, confirmation, healing,
 * aging, clear, the damper test's enable condition), state for state the same as the Python
 * (tests/test_c_dtc.py runs both on random report sequences, built with -fsanitize=undefined).
 *
 * Table (docs/dtc.md): DTC index = kind * 4 + corner (FL FR RL RR); kind 0 is the service
 * damper, kinds 1..8 the sensor tests in SB_SENSOR_KINDS order, 9 the load, 10 the ride
 * height. Memory: 44 x (status u8, debounce s16, three u8 cycle counters, one u8 flag) plus
 * three bytes: 311 bytes (sizeof 312 with padding), no dynamic allocation. Persisting it
 * is the caller's (one struct; after loading, call sb_dtc_power_up, as
 * DtcManager(snapshot=...) does).
 */
#ifndef SHOCKBENCH_DTC_H
#define SHOCKBENCH_DTC_H

#include <stdint.h>

#define SB_DTC_CORNERS 4
#define SB_DTC_KINDS 11
#define SB_N_DTC (SB_DTC_KINDS * SB_DTC_CORNERS)
/* kind and corner of DTC index i (>= 0), by shift and mask: 4 corners */
#define SB_DTC_KIND_OF(i) ((unsigned)(i) >> 2)
#define SB_DTC_CORNER_OF(i) ((unsigned)(i) & 3u)
typedef char sb_dtc_four_corners[SB_DTC_CORNERS == 4 ? 1 : -1];
#define SB_N_SENSOR_KINDS 8 /* kinds 1..8: frame lost, E2E, body and wheel stuck, saturated,
                             level */
#define SB_KIND_DAMPER 0
#define SB_KIND_LOAD 9
#define SB_KIND_RIDE_HEIGHT 10

/* ISO 14229-1 DTCStatusMask bits */
#define SB_TF 0x01u     /* testFailed */
#define SB_TFTOC 0x02u  /* testFailedThisOperationCycle */
#define SB_PDTC 0x04u   /* pendingDTC */
#define SB_CDTC 0x08u   /* confirmedDTC */
#define SB_TNCSLC 0x10u /* testNotCompletedSinceLastClear */
#define SB_TFSLC 0x20u  /* testFailedSinceLastClear */
#define SB_TNCTOC 0x40u /* testNotCompletedThisOperationCycle */
#define SB_WIR 0x80u    /* warningIndicatorRequested */
#define SB_STATUS_CLEARED (SB_TNCSLC | SB_TNCTOC)

/* A monitor's result for one tick (ecu.core.dtc.Report). */
enum sb_report {
    SB_NOT_COMPLETE = 0, SB_PREPASSED = 1, SB_PREFAILED = 2, SB_PASSED = 3, SB_FAILED = 4
};

typedef struct {
    int16_t inc_step, dec_step;          /* 1..32767 */
    int16_t fail_threshold;              /* 1..32767 */
    int16_t pass_threshold;              /* -32768..-1 */
    uint8_t jump_down, jump_up;          /* 0 / 1 */
    int16_t jump_down_value, jump_up_value; /* between the thresholds */
} sb_debounce_t;

typedef struct {
    uint8_t confirm_cycles, heal_cycles, age_cycles; /* 1..255, age >= heal */
    uint8_t warning_indicator;                       /* 0 / 1 */
} sb_cycles_t;

typedef struct {
    sb_debounce_t debounce[SB_DTC_KINDS];
    sb_cycles_t cycles[SB_DTC_KINDS];
    uint8_t damper_requires_sensor_tests_complete;
} sb_dtc_config_t;

typedef struct {
    uint8_t status_u8[SB_N_DTC];
    int16_t debounce_s16[SB_N_DTC];
    uint8_t failed_cycles_u8[SB_N_DTC];
    uint8_t healing_cycles_u8[SB_N_DTC];
    uint8_t aging_cycles_u8[SB_N_DTC];
    uint8_t tf_rose[SB_N_DTC]; /* testFailed rose since the last sb_dtc_take_tf_rises */
    uint8_t n_tf_rose_u8;
    uint8_t ignition_on;
    uint8_t dtc_setting_on; /* ControlDTCSetting: 0 freezes every DTC against reports */
} sb_dtc_t;

static inline void sb_dtc_set_kind(sb_dtc_config_t *cfg, int kind, int16_t inc,
                                   int16_t dec, int16_t fail, int16_t pass,
                                   uint8_t jump_down, uint8_t lamp) {
    sb_debounce_t d;
    sb_cycles_t c;
    d.inc_step = inc;
    d.dec_step = dec;
    d.fail_threshold = fail;
    d.pass_threshold = pass;
    d.jump_down = jump_down;
    d.jump_down_value = 0;
    d.jump_up = 0;
    d.jump_up_value = 0;
    c.confirm_cycles = 1;
    c.heal_cycles = 3;
    c.age_cycles = 40;
    c.warning_indicator = lamp;
    cfg->debounce[kind] = d;
    cfg->cycles[kind] = c;
}

/* ecu.core.dtc.default_config() (docs/dtc.md). */
static inline void sb_dtc_default_config(sb_dtc_config_t *cfg) {
    sb_dtc_set_kind(cfg, SB_KIND_DAMPER, 1, 1, 3, -3, 0, 1);
    sb_dtc_set_kind(cfg, 1, 1, 1, 20, -20, 1, 1);    /* frame lost */
    sb_dtc_set_kind(cfg, 2, 1, 1, 3, -3, 1, 1);      /* frame E2E */
    sb_dtc_set_kind(cfg, 3, 1, 1, 100, -100, 1, 1);  /* body stuck */
    sb_dtc_set_kind(cfg, 4, 4, 1, 200, -200, 0, 1);  /* body saturated */
    sb_dtc_set_kind(cfg, 5, 1, 1, 2, -2, 1, 1);      /* body level */
    sb_dtc_set_kind(cfg, 6, 1, 1, 100, -100, 1, 1);  /* wheel stuck */
    sb_dtc_set_kind(cfg, 7, 4, 1, 200, -200, 0, 1);  /* wheel saturated */
    sb_dtc_set_kind(cfg, 8, 1, 1, 2, -2, 1, 1);      /* wheel level */
    sb_dtc_set_kind(cfg, SB_KIND_LOAD, 1, 1, 30, -2, 1, 0);
    sb_dtc_set_kind(cfg, SB_KIND_RIDE_HEIGHT, 1, 1, 2, -2, 1, 0);
    cfg->damper_requires_sensor_tests_complete = 1;
}

static inline uint8_t sb_inc_u8(uint8_t v) { return v < 255u ? (uint8_t)(v + 1u) : v; }

static inline void sb_dtc_start_cycle_(sb_dtc_t *m) {
    int i;
    for (i = 0; i < SB_N_DTC; i++) {
        m->status_u8[i] = (uint8_t)((m->status_u8[i] & ~SB_TFTOC) | SB_TNCTOC);
        m->debounce_s16[i] = 0; /* Dem: debounce restarts with the cycle */
    }
}

static inline void sb_dtc_end_cycle_(sb_dtc_t *m, const sb_dtc_config_t *cfg) {
    int i;
    for (i = 0; i < SB_N_DTC; i++) {
        unsigned st = m->status_u8[i];
        const sb_cycles_t *cyc = &cfg->cycles[SB_DTC_KIND_OF(i)];
        if (st & SB_TFTOC) {
            m->healing_cycles_u8[i] = 0;
            m->aging_cycles_u8[i] = 0;
        } else if (!(st & SB_TNCTOC)) { /* tested and passed, no failure this cycle */
            st &= ~SB_PDTC;
            m->failed_cycles_u8[i] = 0; /* confirmation needs consecutive failed cycles */
            if (st & SB_WIR) {
                m->healing_cycles_u8[i] = sb_inc_u8(m->healing_cycles_u8[i]);
                if (m->healing_cycles_u8[i] >= cyc->heal_cycles) st &= ~SB_WIR;
            }
            if (st & SB_CDTC) {
                m->aging_cycles_u8[i] = sb_inc_u8(m->aging_cycles_u8[i]);
                if (m->aging_cycles_u8[i] >= cyc->age_cycles) {
                    st &= ~(SB_CDTC | SB_WIR);
                    m->aging_cycles_u8[i] = 0;
                    m->healing_cycles_u8[i] = 0;
                }
            }
        } /* not tested this cycle: counters frozen */
        m->status_u8[i] = (uint8_t)st;
    }
}

/* A fresh memory (every status 0x50, counters zero) in its first operation cycle. */
static inline void sb_dtc_init(sb_dtc_t *m) {
    int i;
    for (i = 0; i < SB_N_DTC; i++) {
        m->status_u8[i] = SB_STATUS_CLEARED;
        m->debounce_s16[i] = 0;
        m->failed_cycles_u8[i] = 0;
        m->healing_cycles_u8[i] = 0;
        m->aging_cycles_u8[i] = 0;
        m->tf_rose[i] = 0;
    }
    m->n_tf_rose_u8 = 0;
    m->ignition_on = 1;
    m->dtc_setting_on = 1;
    sb_dtc_start_cycle_(m);
}

/* Power-up on a restored memory: the stored cycle ended with the power; a new one starts. */
static inline void sb_dtc_power_up(sb_dtc_t *m, const sb_dtc_config_t *cfg) {
    int i;
    if (m->ignition_on) sb_dtc_end_cycle_(m, cfg);
    for (i = 0; i < SB_N_DTC; i++) m->tf_rose[i] = 0;
    m->n_tf_rose_u8 = 0;
    m->ignition_on = 1;
    m->dtc_setting_on = 1;
    sb_dtc_start_cycle_(m);
}

/* Ignition level: the edges end and start operation cycles. */
static inline void sb_dtc_set_ignition(sb_dtc_t *m, const sb_dtc_config_t *cfg, int on) {
    if (on && !m->ignition_on) {
        m->ignition_on = 1;
        sb_dtc_start_cycle_(m);
    } else if (!on && m->ignition_on) {
        sb_dtc_end_cycle_(m, cfg);
        m->ignition_on = 0;
    }
}

/* End the current cycle (if any) and start a new one. */
static inline void sb_dtc_start_operation_cycle(sb_dtc_t *m, const sb_dtc_config_t *cfg) {
    if (m->ignition_on) sb_dtc_end_cycle_(m, cfg);
    m->ignition_on = 1;
    sb_dtc_start_cycle_(m);
}

/* The damper test of `corner` may run: no sensor test failing (testFailed, failed this
 * cycle or a pre-failed counter), every sensor test completed this cycle if configured, and
 * the load test not failing now. */
static inline int sb_dtc_damper_enabled(const sb_dtc_t *m, const sb_dtc_config_t *cfg,
                                        int corner) {
    int k, i;
    for (k = 1; k <= SB_N_SENSOR_KINDS; k++) {
        unsigned st;
        i = k * SB_DTC_CORNERS + corner;
        st = m->status_u8[i];
        if ((st & (SB_TF | SB_TFTOC)) || m->debounce_s16[i] > 0) return 0;
        if (cfg->damper_requires_sensor_tests_complete && (st & SB_TNCTOC)) return 0;
    }
    i = SB_KIND_LOAD * SB_DTC_CORNERS + corner;
    return !((m->status_u8[i] & SB_TF) || m->debounce_s16[i] > 0);
}

static inline void sb_dtc_qualified_failed_(sb_dtc_t *m, const sb_dtc_config_t *cfg, int i) {
    unsigned st = m->status_u8[i];
    const sb_cycles_t *cyc = &cfg->cycles[SB_DTC_KIND_OF(i)];
    if (!(st & SB_TFTOC)) m->failed_cycles_u8[i] = sb_inc_u8(m->failed_cycles_u8[i]);
    if (!(st & SB_TF) && !m->tf_rose[i]) {
        m->tf_rose[i] = 1;
        m->n_tf_rose_u8++; /* at most SB_N_DTC */
    }
    st = (st | SB_TF | SB_TFTOC | SB_PDTC | SB_TFSLC) & ~(SB_TNCTOC | SB_TNCSLC);
    if (m->failed_cycles_u8[i] >= cyc->confirm_cycles) {
        st |= SB_CDTC;
        if (cyc->warning_indicator) st |= SB_WIR;
    }
    m->healing_cycles_u8[i] = 0;
    m->aging_cycles_u8[i] = 0;
    m->status_u8[i] = (uint8_t)st;
}

/* One monitor result for DTC `index` (no enable-condition check). Returns -1 for a result
 * outside enum sb_report (nothing changes), else 0. */
static inline int sb_dtc_report(sb_dtc_t *m, const sb_dtc_config_t *cfg, int index,
                                int result) {
    const sb_debounce_t *deb = &cfg->debounce[SB_DTC_KIND_OF(index)];
    int32_t cnt = m->debounce_s16[index]; /* frozen: not complete, ignition off, setting off */
    if (result == SB_NOT_COMPLETE || !m->ignition_on || !m->dtc_setting_on) return 0;
    if ((result == SB_PASSED || result == SB_PREPASSED) && cnt == deb->pass_threshold &&
        !(m->status_u8[index] & (SB_TF | SB_TNCTOC | SB_TNCSLC))) {
        return 0; /* passed and qualified already */
    }
    if (result == SB_PREFAILED) {
        if (deb->jump_up && cnt < deb->jump_up_value) cnt = deb->jump_up_value;
        cnt += deb->inc_step; /* |cnt|, step <= 2^15: no int32 overflow */
        if (cnt > deb->fail_threshold) cnt = deb->fail_threshold;
    } else if (result == SB_PREPASSED) {
        if (deb->jump_down && cnt > deb->jump_down_value) cnt = deb->jump_down_value;
        cnt -= deb->dec_step;
        if (cnt < deb->pass_threshold) cnt = deb->pass_threshold;
    } else if (result == SB_FAILED) {
        cnt = deb->fail_threshold;
    } else if (result == SB_PASSED) {
        cnt = deb->pass_threshold;
    } else {
        return -1;
    }
    m->debounce_s16[index] = (int16_t)cnt;
    if (cnt >= deb->fail_threshold) {
        sb_dtc_qualified_failed_(m, cfg, index);
    } else if (cnt <= deb->pass_threshold) {
        m->status_u8[index] = (uint8_t)(m->status_u8[index] & ~(SB_TF | SB_TNCTOC | SB_TNCSLC));
    }
    return 0;
}

/* One tick of results (DtcManager.step): sensors[c] in SB_SENSOR_KINDS order, then load
 * and ride height, then each damper result unless the corner's damper test is disabled. */
static inline void sb_dtc_step(sb_dtc_t *m, const sb_dtc_config_t *cfg,
                        const uint8_t damper[SB_DTC_CORNERS],
                        const uint8_t sensors[SB_DTC_CORNERS][SB_N_SENSOR_KINDS],
                        const uint8_t load[SB_DTC_CORNERS],
                        const uint8_t ride_height[SB_DTC_CORNERS]) {
    int c, k;
    for (c = 0; c < SB_DTC_CORNERS; c++) {
        for (k = 0; k < SB_N_SENSOR_KINDS; k++) {
            if (sensors[c][k]) (void)sb_dtc_report(m, cfg, (k + 1) * SB_DTC_CORNERS + c,
                                                   sensors[c][k]);
        }
        if (load[c]) (void)sb_dtc_report(m, cfg, SB_KIND_LOAD * SB_DTC_CORNERS + c, load[c]);
        if (ride_height[c]) {
            (void)sb_dtc_report(m, cfg, SB_KIND_RIDE_HEIGHT * SB_DTC_CORNERS + c,
                                ride_height[c]);
        }
    }
    for (c = 0; c < SB_DTC_CORNERS; c++) {
        if (damper[c] && sb_dtc_damper_enabled(m, cfg, c)) {
            (void)sb_dtc_report(m, cfg, c, damper[c]);
        }
    }
}

/* ClearDiagnosticInformation: every DTC (index -1) or DTC `index`. */
static inline void sb_dtc_clear(sb_dtc_t *m, int index) {
    int i = index < 0 ? 0 : index;
    int end = index < 0 ? SB_N_DTC : index + 1;
    for (; i < end; i++) {
        m->status_u8[i] = SB_STATUS_CLEARED;
        m->debounce_s16[i] = 0;
        m->failed_cycles_u8[i] = 0;
        m->healing_cycles_u8[i] = 0;
        m->aging_cycles_u8[i] = 0;
        if (m->tf_rose[i]) {
            m->tf_rose[i] = 0;
            m->n_tf_rose_u8--;
        }
    }
}

/* The freeze-frame trigger: writes the indices whose testFailed rose since the last call
 * (table order) to out[], resets them, returns how many. */
static inline int sb_dtc_take_tf_rises(sb_dtc_t *m, int out[SB_N_DTC]) {
    int i, n = 0;
    if (!m->n_tf_rose_u8) return 0;
    for (i = 0; i < SB_N_DTC; i++) {
        if (m->tf_rose[i]) {
            out[n++] = i;
            m->tf_rose[i] = 0;
        }
    }
    m->n_tf_rose_u8 = 0;
    return n;
}

/* Any DTC requesting the warning indicator (the amber lamp). */
/* The 3-byte ISO 14229-1 DTC of table entry `index` (ecu.core.dtc.dtc_code): the SAE J2012
 * code C1A<group><corner> << 8 | the failure-type byte of its kind (docs/dtc.md). */
static const uint8_t SB_DTC_KIND_GROUP[SB_DTC_KINDS] = {0x0, 0x1, 0x1, 0x2, 0x2, 0x2, 0x3, 0x3,
                                                        0x3, 0x4, 0x5};
static const uint8_t SB_DTC_KIND_FTB[SB_DTC_KINDS] = {0x92, 0x87, 0x83, 0x2A, 0x22, 0x28, 0x2A,
                                                      0x22, 0x28, 0x64, 0x64};
#define SB_DTC_C1A00 0x5A00u /* 'C' = 01, '1' = 01, 'A' = 1010, '0', '0' (J2012 bit layout) */

static inline uint32_t sb_dtc_code(int index) {
    unsigned kind = SB_DTC_KIND_OF(index), corner = SB_DTC_CORNER_OF(index);
    uint32_t code = SB_DTC_C1A00 + ((uint32_t)SB_DTC_KIND_GROUP[kind] << 4) + corner;
    return (code << 8) | SB_DTC_KIND_FTB[kind];
}

static inline int sb_dtc_amber_lamp(const sb_dtc_t *m) {
    int i;
    for (i = 0; i < SB_N_DTC; i++) {
        if (m->status_u8[i] & SB_WIR) return 1;
    }
    return 0;
}

#endif /* SHOCKBENCH_DTC_H */
