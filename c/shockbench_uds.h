/* The Shockbench ECU's UDS server in C99: ecu/uds_server.py's UdsServer over
 * ecu/diagnostics.py's NodeDiagnostics, response for response the same as the Python
 * (tests/test_c_node.py, built with -fsanitize=undefined). It answers one request at a time;
 * the transport (ISO-TP, the firmware's CanTp) is the caller's. Services and byte layouts:
 * docs/dtc.md ("Reading and clearing the DTCs over UDS").
 *
 * - 0x10 DiagnosticSessionControl (default, extended; a non-default session ends after
 *   SB_UDS_S3_MS without a request), 0x3E TesterPresent, 0x85 ControlDTCSetting (extended
 *   session), 0x11 ECUReset (hard, soft: the request is left in `reset_requested` for the
 *   caller to carry out), 0x14 ClearDiagnosticInformation (all, or one DTC), 0x19
 *   ReadDTCInformation (0x01, 0x02, 0x03, 0x04, 0x06, 0x0A, 0x14), 0x22 ReadDataByIdentifier.
 * - Negative responses as ISO 14229-1 orders the checks; a functionally addressed request
 *   gets no 0x11 / 0x12 / 0x31 / 0x7F negative response; suppressPosRspMsgIndicationBit.
 * - No allocation, no division instruction (the fault detection counter's scaling is the
 *   shift-subtract sb_udiv_frac).
 */
#ifndef SHOCKBENCH_UDS_H
#define SHOCKBENCH_UDS_H

#include <stdint.h>

#include "shockbench_node.h"

#define SB_UDS_S3_MS 5000u
#define SB_UDS_P2_MS 50u
#define SB_UDS_P2_STAR_10MS 500u
#define SB_UDS_SESSION_DEFAULT 0x01u
#define SB_UDS_SESSION_EXTENDED 0x03u
#define SB_UDS_STATUS_AVAILABILITY 0xFFu
#define SB_UDS_CLEAR_ALL 0xFFFFFFu
#define SB_DID_DAMPER_STATUS 0xFD00u
#define SB_DID_LOAD 0xFD10u
#define SB_DID_CYCLE_TIME 0xFD20u
#define SB_DID_SENSOR_COUNTS 0xFD30u
#define SB_DID_SOFTWARE_VERSION 0xF195u

enum sb_uds_nrc {
    SB_NRC_SERVICE_NOT_SUPPORTED = 0x11, SB_NRC_SUBFUNCTION_NOT_SUPPORTED = 0x12,
    SB_NRC_INCORRECT_LENGTH = 0x13, SB_NRC_RESPONSE_TOO_LONG = 0x14,
    SB_NRC_CONDITIONS_NOT_CORRECT = 0x22, SB_NRC_REQUEST_OUT_OF_RANGE = 0x31,
    SB_NRC_NOT_IN_ACTIVE_SESSION = 0x7F
};

typedef struct {
    sb_node_t *node;
    const uint8_t *version; /* DID 0xF195's bytes */
    uint8_t version_len;
    uint8_t session;
    uint8_t has_request;
    uint32_t last_request_ms;
    int16_t reset_requested; /* -1: none; else the ECUReset type, for the caller */
} sb_uds_t;

static inline void sb_uds_init(sb_uds_t *u, sb_node_t *node, const uint8_t *version,
                               uint8_t version_len) {
    u->node = node;
    u->version = version;
    u->version_len = version_len;
    u->session = SB_UDS_SESSION_DEFAULT;
    u->has_request = 0;
    u->last_request_ms = 0;
    u->reset_requested = -1;
}

/* The response under construction; a write past `cap` marks it too long. */
typedef struct {
    uint8_t *p;
    int n, cap, too_long;
} sb_uds_out_t;

static inline void sb_uds_put_(sb_uds_out_t *o, uint32_t v, int bytes) {
    int k;
    for (k = bytes - 1; k >= 0; k--) {
        if (o->n < o->cap) o->p[o->n] = (uint8_t)(v >> (8 * k));
        else o->too_long = 1;
        o->n++;
    }
}

static inline uint32_t sb_uds_clip_(int64_t v, uint32_t top) {
    return v < 0 ? 0u : (v > (int64_t)top ? top : (uint32_t)v);
}

static inline void sb_uds_damper_status_(sb_uds_out_t *o, int64_t state, int64_t health,
                                         int64_t conf, int64_t vrel) {
    sb_uds_put_(o, sb_uds_clip_(state, 0xFF), 1);
    sb_uds_put_(o, sb_uds_clip_(health, 0xFFFF), 2);
    sb_uds_put_(o, sb_uds_clip_(conf, 0xFF), 1);
    sb_uds_put_(o, sb_uds_clip_(vrel, 0xFFFF), 2);
}

static inline void sb_uds_load_status_(sb_uds_out_t *o, int64_t load, int64_t ride_load,
                                       int64_t near_stop, int trusted) {
    sb_uds_put_(o, sb_uds_clip_(load, 0xFFFF), 2);
    sb_uds_put_(o, sb_uds_clip_(ride_load, 0xFFFF), 2);
    sb_uds_put_(o, sb_uds_clip_(near_stop, 0xFFFF), 2);
    sb_uds_put_(o, trusted ? 1u : 0u, 1);
}

static inline void sb_uds_cycle_time_(sb_uds_out_t *o, uint16_t cycle, uint32_t tick,
                                      int64_t speed_q9_7) {
    sb_uds_put_(o, cycle, 2);
    sb_uds_put_(o, tick, 4);
    sb_uds_put_(o, speed_q9_7 >= 0 && speed_q9_7 < 0xFFFF ? (uint32_t)speed_q9_7 : 0xFFFFu, 2);
}

static inline void sb_uds_sensor_counts_(sb_uds_out_t *o, int16_t body, int16_t wheel,
                                         int16_t ride) {
    sb_uds_put_(o, (uint16_t)body, 2);
    sb_uds_put_(o, (uint16_t)wheel, 2);
    sb_uds_put_(o, (uint16_t)ride, 2);
}

/* The DTC index of a 3-byte code, or -1. */
static inline int sb_uds_dtc_index_(uint32_t code) {
    int i;
    for (i = 0; i < SB_N_DTC; i++) if (sb_dtc_code(i) == code) return i;
    return -1;
}

/* ISO 14229-1's -128..+127 (ecu.diagnostics.fault_detection_counter). */
static inline int sb_uds_fdc_(const sb_core_t *core, int index) {
    const sb_debounce_t *d = &core->dtc_cfg.debounce[SB_DTC_KIND_OF(index)];
    int32_t c = core->dtc.debounce_s16[index];
    uint32_t q;
    if (c >= 0) {
        q = sb_udiv_frac((uint32_t)c * 127u, (uint32_t)d->fail_threshold, 0);
        return q > 127u ? 127 : (int)q;
    }
    q = sb_udiv_frac((uint32_t)(-c) * 128u, (uint32_t)(-(int32_t)d->pass_threshold), 0);
    return q > 128u ? -128 : -(int)q;
}

static inline const sb_ff_record_t *sb_uds_record_(const sb_core_t *core, int index,
                                                   int number) {
    const sb_ff_record_t *r = number == 1 ? &core->ff.first[index] : &core->ff.latest[index];
    return r->present ? r : 0;
}

/* A freeze frame's four DIDs (ecu.diagnostics.snapshot_record_data). */
static inline void sb_uds_snapshot_(sb_uds_out_t *o, const sb_ff_record_t *r, int corner) {
    sb_uds_put_(o, SB_DID_CYCLE_TIME, 2);
    sb_uds_cycle_time_(o, r->cycle_u16, r->tick_u32, r->speed_q9_7);
    sb_uds_put_(o, SB_DID_DAMPER_STATUS + (uint32_t)corner, 2);
    sb_uds_damper_status_(o, r->state_u8, r->health_u16, r->confidence_u8, r->vrel_rms_u16);
    sb_uds_put_(o, SB_DID_LOAD + (uint32_t)corner, 2);
    sb_uds_load_status_(o, r->load_kg_u16, r->ride_load_kg_u16, r->near_stop_u16,
                        r->ride_trusted_u8);
    sb_uds_put_(o, SB_DID_SENSOR_COUNTS + (uint32_t)corner, 2);
    sb_uds_sensor_counts_(o, r->body_q4_11, r->wheel_q4_11, r->ride_s12);
}

/* One DID's data; returns 0 or an NRC. */
static inline int sb_uds_did_(const sb_uds_t *u, uint32_t did, sb_uds_out_t *o) {
    const sb_node_t *n = u->node;
    const sb_core_t *k = n->core;
    int k2;
    if (did == SB_DID_SOFTWARE_VERSION) {
        for (k2 = 0; k2 < u->version_len; k2++) sb_uds_put_(o, u->version[k2], 1);
        return 0;
    }
    if (did >= SB_DID_LOAD && did < SB_DID_LOAD + 4) {
        int c = (int)(did - SB_DID_LOAD);
        sb_uds_load_status_(o, k->est.ms_est_kg[c], sb_est_ride_load_kg(&k->est, k->cal, c),
                            k->est.stop_frac_q15[c], k->est.ride_trusted[c]);
        return 0;
    }
    if (did == SB_DID_CYCLE_TIME) {
        sb_uds_cycle_time_(o, k->ff.cycle_u16, k->ff.tick_u32,
                           n->has_newest ? sb_node_speed_at_(n, n->newest_tick) : -1);
        return 0;
    }
    if (did >= SB_DID_SENSOR_COUNTS && did < SB_DID_SENSOR_COUNTS + 4) {
        int c = (int)(did - SB_DID_SENSOR_COUNTS);
        if (!n->has_output) return SB_NRC_CONDITIONS_NOT_CORRECT; /* no sample yet */
        sb_uds_sensor_counts_(o, k->last_body[c], k->last_wheel[c], k->est.rh_held_s16[c]);
        return 0;
    }
    if (did >= SB_DID_DAMPER_STATUS && did < SB_DID_DAMPER_STATUS + 4) {
        const sb_corner_status_t *s = &k->corners[did - SB_DID_DAMPER_STATUS];
        if (!n->has_output) return SB_NRC_CONDITIONS_NOT_CORRECT;
        sb_uds_damper_status_(o, s->state, s->health_q15, s->confidence_halfpct,
                              s->vrel_rms_q6_mmps);
        return 0;
    }
    return SB_NRC_REQUEST_OUT_OF_RANGE;
}

static inline void sb_uds_enter_session_(sb_uds_t *u, uint8_t session) {
    if (session == SB_UDS_SESSION_DEFAULT) {
        u->node->core->dtc.dtc_setting_on = 1; /* DTC setting ends with the session */
    }
    u->session = session;
}

/* DTC and status of every DTC (all) or of those with a bit of mask set. */
static inline void sb_uds_records_(const sb_core_t *k, int all, uint8_t mask, sb_uds_out_t *o) {
    int i;
    for (i = 0; i < SB_N_DTC; i++) {
        if (all || (k->dtc.status_u8[i] & mask)) {
            sb_uds_put_(o, sb_dtc_code(i), 3);
            sb_uds_put_(o, k->dtc.status_u8[i], 1);
        }
    }
}

/* 0x19; returns 0 or an NRC. */
static inline int sb_uds_read_dtc_(sb_uds_t *u, const uint8_t *req, int len, sb_uds_out_t *o) {
    const sb_core_t *k = u->node->core;
    uint8_t sub;
    int i, number, index, record;
    if (len < 2) return SB_NRC_INCORRECT_LENGTH;
    sub = req[1];
    if (sub != 0x01 && sub != 0x02 && sub != 0x03 && sub != 0x04 && sub != 0x06 && sub != 0x0A
        && sub != 0x14) {
        return SB_NRC_SUBFUNCTION_NOT_SUPPORTED;
    }
    sb_uds_put_(o, 0x59, 1);
    sb_uds_put_(o, sub, 1);
    switch (sub) {
    case 0x01: {
        int count = 0;
        if (len != 3) return SB_NRC_INCORRECT_LENGTH;
        for (i = 0; i < SB_N_DTC; i++) if (k->dtc.status_u8[i] & req[2]) count++;
        sb_uds_put_(o, SB_UDS_STATUS_AVAILABILITY, 1);
        sb_uds_put_(o, 0x01, 1); /* DTCFormatIdentifier ISO 14229-1 */
        sb_uds_put_(o, (uint32_t)count, 2);
        return 0;
    }
    case 0x02:
        if (len != 3) return SB_NRC_INCORRECT_LENGTH;
        sb_uds_put_(o, SB_UDS_STATUS_AVAILABILITY, 1);
        sb_uds_records_(k, 0, req[2], o);
        return 0;
    case 0x0A:
        if (len != 2) return SB_NRC_INCORRECT_LENGTH;
        sb_uds_put_(o, SB_UDS_STATUS_AVAILABILITY, 1);
        sb_uds_records_(k, 1, 0, o);
        return 0;
    case 0x03:
        if (len != 2) return SB_NRC_INCORRECT_LENGTH;
        for (i = 0; i < SB_N_DTC; i++) {
            for (number = 1; number <= 2; number++) {
                if (sb_uds_record_(k, i, number)) {
                    sb_uds_put_(o, sb_dtc_code(i), 3);
                    sb_uds_put_(o, (uint32_t)number, 1);
                }
            }
        }
        return 0;
    case 0x14:
        if (len != 2) return SB_NRC_INCORRECT_LENGTH;
        for (i = 0; i < SB_N_DTC; i++) {
            int fdc = sb_uds_fdc_(k, i);
            if (fdc > 0 && fdc < 127) { /* prefailed, not yet failed */
                sb_uds_put_(o, sb_dtc_code(i), 3);
                sb_uds_put_(o, (uint32_t)fdc, 1);
            }
        }
        return 0;
    default: break; /* 0x04, 0x06: DTC and record number */
    }
    if (len != 6) return SB_NRC_INCORRECT_LENGTH;
    index = sb_uds_dtc_index_(((uint32_t)req[2] << 16) | ((uint32_t)req[3] << 8) | req[4]);
    if (index < 0) return SB_NRC_REQUEST_OUT_OF_RANGE;
    record = req[5];
    if (sub == 0x04 ? !(record == 1 || record == 2 || record == 0xFF)
                    : !((record >= 1 && record <= 4) || record == 0xFF)) {
        return SB_NRC_REQUEST_OUT_OF_RANGE;
    }
    for (i = 2; i < 5; i++) sb_uds_put_(o, req[i], 1);
    sb_uds_put_(o, k->dtc.status_u8[index], 1);
    if (sub == 0x04) {
        for (number = 1; number <= 2; number++) {
            const sb_ff_record_t *r = sb_uds_record_(k, index, number);
            if ((record == number || record == 0xFF) && r) { /* not stored: left out */
                sb_uds_put_(o, (uint32_t)number, 1);
                sb_uds_put_(o, 4, 1); /* four DIDs */
                sb_uds_snapshot_(o, r, (int)SB_DTC_CORNER_OF(index));
            }
        }
    } else {
        const uint8_t values[4] = {k->dtc.failed_cycles_u8[index],
                                   k->dtc.healing_cycles_u8[index],
                                   k->dtc.aging_cycles_u8[index], k->ff.occurrences_u8[index]};
        for (number = 1; number <= 4; number++) {
            if (record == number || record == 0xFF) {
                sb_uds_put_(o, (uint32_t)number, 1);
                sb_uds_put_(o, values[number - 1], 1);
            }
        }
    }
    return 0;
}

/* The response to one request into resp[0..cap); returns its length, 0 for no response
 * (suppressed, an empty request). A response longer than cap is NRC 0x14. */
static inline int sb_uds_handle(sb_uds_t *u, const uint8_t *req, int len, int functional,
                                uint32_t now_ms, uint8_t *resp, int cap) {
    sb_uds_out_t o;
    uint8_t sid;
    int nrc = 0, with_sub, suppress;
    if (len <= 0) return 0;
    if (u->session != SB_UDS_SESSION_DEFAULT && u->has_request
        && now_ms - u->last_request_ms > SB_UDS_S3_MS) {
        sb_uds_enter_session_(u, SB_UDS_SESSION_DEFAULT);
    }
    u->last_request_ms = now_ms;
    u->has_request = 1;
    sid = req[0];
    o.p = resp;
    o.n = 0;
    o.cap = cap;
    o.too_long = 0;
    with_sub = sid == 0x10 || sid == 0x11 || sid == 0x3E || sid == 0x85;
    suppress = with_sub && len > 1 && (req[1] & 0x80u);
    switch (sid) {
    case 0x10: {
        uint8_t sub;
        if (len != 2) { nrc = SB_NRC_INCORRECT_LENGTH; break; }
        sub = (uint8_t)(req[1] & 0x7Fu);
        if (sub != SB_UDS_SESSION_DEFAULT && sub != SB_UDS_SESSION_EXTENDED) {
            nrc = SB_NRC_SUBFUNCTION_NOT_SUPPORTED;
            break;
        }
        sb_uds_enter_session_(u, sub);
        sb_uds_put_(&o, 0x50, 1);
        sb_uds_put_(&o, sub, 1);
        sb_uds_put_(&o, SB_UDS_P2_MS, 2);
        sb_uds_put_(&o, SB_UDS_P2_STAR_10MS, 2);
        break;
    }
    case 0x11: {
        uint8_t type;
        if (len != 2) { nrc = SB_NRC_INCORRECT_LENGTH; break; }
        type = (uint8_t)(req[1] & 0x7Fu);
        if (type != 0x01 && type != 0x03) { nrc = SB_NRC_SUBFUNCTION_NOT_SUPPORTED; break; }
        u->reset_requested = type;
        sb_uds_put_(&o, 0x51, 1);
        sb_uds_put_(&o, type, 1);
        break;
    }
    case 0x14: {
        uint32_t group;
        int index = -1;
        if (len != 4) { nrc = SB_NRC_INCORRECT_LENGTH; break; }
        group = ((uint32_t)req[1] << 16) | ((uint32_t)req[2] << 8) | req[3];
        if (group != SB_UDS_CLEAR_ALL) {
            index = sb_uds_dtc_index_(group);
            if (index < 0) { nrc = SB_NRC_REQUEST_OUT_OF_RANGE; break; }
        }
        sb_node_clear_dtcs(u->node, index);
        sb_uds_put_(&o, 0x54, 1);
        break;
    }
    case 0x19:
        nrc = sb_uds_read_dtc_(u, req, len, &o);
        break;
    case 0x22: {
        int k;
        if (len < 3 || (len & 1) == 0) { nrc = SB_NRC_INCORRECT_LENGTH; break; }
        sb_uds_put_(&o, 0x62, 1);
        for (k = 1; k < len && !nrc; k += 2) {
            uint32_t did = ((uint32_t)req[k] << 8) | req[k + 1];
            sb_uds_put_(&o, did, 2);
            nrc = sb_uds_did_(u, did, &o);
        }
        break;
    }
    case 0x3E:
        if (len != 2) { nrc = SB_NRC_INCORRECT_LENGTH; break; }
        if ((req[1] & 0x7Fu) != 0x00) { nrc = SB_NRC_SUBFUNCTION_NOT_SUPPORTED; break; }
        sb_uds_put_(&o, 0x7E, 1);
        sb_uds_put_(&o, 0x00, 1);
        break;
    case 0x85: {
        uint8_t setting;
        if (u->session == SB_UDS_SESSION_DEFAULT) { /* before the length check */
            nrc = SB_NRC_NOT_IN_ACTIVE_SESSION;
            break;
        }
        if (len != 2 && len != 5) { nrc = SB_NRC_INCORRECT_LENGTH; break; }
        setting = (uint8_t)(req[1] & 0x7Fu);
        if (setting != 0x01 && setting != 0x02) { nrc = SB_NRC_SUBFUNCTION_NOT_SUPPORTED; break; }
        if (len == 5 && (((uint32_t)req[2] << 16) | ((uint32_t)req[3] << 8) | req[4])
                            != SB_UDS_CLEAR_ALL) {
            nrc = SB_NRC_REQUEST_OUT_OF_RANGE;
            break;
        }
        u->node->core->dtc.dtc_setting_on = setting == 0x01;
        sb_uds_put_(&o, 0xC5, 1);
        sb_uds_put_(&o, setting, 1);
        break;
    }
    default:
        nrc = SB_NRC_SERVICE_NOT_SUPPORTED;
        break;
    }
    if (!nrc && o.too_long) nrc = SB_NRC_RESPONSE_TOO_LONG;
    if (nrc) {
        if (functional && (nrc == SB_NRC_SERVICE_NOT_SUPPORTED
                           || nrc == SB_NRC_SUBFUNCTION_NOT_SUPPORTED
                           || nrc == SB_NRC_REQUEST_OUT_OF_RANGE
                           || nrc == SB_NRC_NOT_IN_ACTIVE_SESSION)) {
            return 0;
        }
        if (cap < 3) return 0;
        resp[0] = 0x7F;
        resp[1] = sid;
        resp[2] = (uint8_t)nrc;
        return 3;
    }
    return suppress ? 0 : o.n;
}

#endif /* SHOCKBENCH_UDS_H */
