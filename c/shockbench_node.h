/* The Shockbench ECU between the CAN frames and the core, in C99: ecu/node.py's EcuNode and
 * TickAligner with ecu/io.py's frame checks, frame for frame the same as the Python
 * (tests/test_c_node.py, built with -fsanitize=undefined).
 *
 * Before this header, include the calibration (`shockbench calibrate --c-header`) and the
 * three files `shockbench dbc --c-source DIR` writes: shockbench.h (cantools' pack and
 * unpack functions; compile its shockbench.c with the firmware) and shockbench_e2e_ids.h.
 *
 * - sb_node_on_frame: one received frame. The four ACCEL_<C> streams are gathered by their
 *   SAMPLE_TICK (unwrapped from 16 bits) into ticks, released in order with no gaps: when all
 *   four corners have delivered one, or once a frame SB_NODE_WINDOW_TICKS newer arrived (the
 *   missing corners go to the core as not ok); gaps are filled with empty ticks, a jump of
 *   more than SB_NODE_MAX_GAP_TICKS resynchronises, late and duplicate samples are counted
 *   and dropped. Each tick steps the core with the latest VEHICLE_SPEED (-1 when older than
 *   SB_NODE_SPEED_STALE_TICKS) and RIDE_HEIGHT values (0 when older than 1 s; fresh on the
 *   first step after a valid frame, per corner where SENSOR_STATUS is 0 and the value is not
 *   at a 12-bit limit). A frame of a wrong length, a failed E2E check (CRC, counter repeated
 *   or out of sequence), a remote or an error frame is counted by kind and not used; 29-bit
 *   ids and ids that are not the ECU's inputs are ignored.
 * - Output through `send`: DAMPER_STATUS_<C> of every fitted corner when tick % 20 == 0,
 *   DTC_REPORT of every DTC on the first step and when tick % 200 == 0, else of each DTC
 *   whose status changed; E2E protected with the stream's alive counter.
 * - OPERATION_CYCLE: an IGNITION 0 -> 1 edge (or a new CYCLE_NUMBER) starts an operation
 *   cycle; 1 -> 0 steps what is pending and reports every status.
 * - `persist` is called wherever the event memory may have changed (first step, a status
 *   change, a new cycle, a clear, the end); the caller writes it (sb_nvm_store_words) if it
 *   differs from what it holds.
 * - sb_node_on_idle (no frame for a while) steps what is pending; sb_node_finish also
 *   reports every status and persists.
 *
 * Ticks are int64 (the Python's are unbounded). No allocation, no division, bounded loops:
 * a frame releases at most SB_NODE_MAX_GAP_TICKS + SB_NODE_WINDOW_TICKS ticks.
 * c/shockbench_uds.h serves UDS on a node.
 */
#ifndef SHOCKBENCH_NODE_H
#define SHOCKBENCH_NODE_H

#include <stdint.h>

#include "shockbench_core.h"
#include "shockbench_e2e.h"

#define SB_NODE_WINDOW_TICKS 2
#define SB_NODE_MAX_GAP_TICKS 200
#define SB_NODE_SLOTS 4 /* pending ticks span at most SB_NODE_WINDOW_TICKS + 1 */
#define SB_NODE_STATUS_EVERY_TICKS 20  /* DAMPER_STATUS cycle / ACCEL cycle (DBC) */
#define SB_NODE_DTC_EVERY_TICKS 200    /* DTC_REPORT cycle / ACCEL cycle */
#define SB_NODE_SPEED_STALE_TICKS 20   /* 5 missed 20 ms VEHICLE_SPEED frames */
#define SB_NODE_RIDE_STALE_TICKS 200   /* RIDE_HEIGHT older than 1 s reads 0 */
#define SB_NODE_MAX_DELTA_COUNTER 3    /* up to 2 lost frames in a row still OK */
#define SB_NODE_TICK_MODULO 65536
#define SB_NODE_RIDE_RAW_MIN (-2048)
#define SB_NODE_RIDE_RAW_MAX 2047

/* The core step a tick goes to: a build may route it through its own function with
 * sb_core_step's parameters (a data logger, a test tap) by defining this first. */
#ifndef SB_NODE_CORE_STEP
#define SB_NODE_CORE_STEP sb_core_step
#endif

/* A classic CAN frame. */
#define SB_FRAME_REMOTE 0x01u
#define SB_FRAME_ERROR 0x02u
#define SB_FRAME_EXTENDED 0x04u /* a 29-bit id: never one of the DBC's, ignored */
typedef struct {
    uint32_t id;
    uint8_t flags;
    uint8_t len; /* data bytes, 0..8 */
    uint8_t data[8];
} sb_frame_t;

/* What a refused frame is counted as (the FrameError kinds of ecu/io.py). */
enum sb_node_error {
    SB_NODE_ERR_NOT_DATA = 0, /* remote or error frame on a received id (UnknownFrameError) */
    SB_NODE_ERR_LENGTH = 1,   /* FrameLengthError */
    SB_NODE_ERR_CRC = 2,      /* E2ECrcError */
    SB_NODE_ERR_COUNTER = 3,  /* E2ECounterError: repeated or out of sequence */
    SB_NODE_N_ERRORS = 4
};

/* The received streams, in the order of their E2E receivers. */
enum { SB_RX_ACCEL_FL = 0, SB_RX_RIDE = 4, SB_RX_SPEED = 5, SB_RX_CYCLE = 6, SB_RX_STREAMS = 7 };
/* The transmitted streams, in the order of their alive counters. */
enum { SB_TX_DTC_REPORT = 4, SB_TX_STREAMS = 5 };

typedef void (*sb_node_send_fn)(void *ctx, const sb_frame_t *frame);
typedef void (*sb_node_persist_fn)(void *ctx, const sb_core_t *core);

typedef struct {
    int64_t tick;    /* unwrapped sample tick the slot holds */
    uint8_t present; /* bit c: corner c delivered; 0: free */
    int16_t body_q4_11[SB_EST_CORNERS];
    int16_t wheel_q4_11[SB_EST_CORNERS];
} sb_node_slot_t;

typedef struct {
    sb_core_t *core;
    sb_node_send_fn send;
    sb_node_persist_fn persist; /* may be 0 */
    void *ctx;
    /* tick aligner */
    sb_node_slot_t slots[SB_NODE_SLOTS];
    int64_t next_tick, newest_tick;
    uint8_t has_next, has_newest;
    uint32_t late_frames, duplicate_frames, resyncs;
    /* frames */
    sb_e2e_receiver_t rx[SB_RX_STREAMS];
    uint8_t tx_counter[SB_TX_STREAMS];
    int32_t speed_q9_7;
    int64_t speed_tick;
    uint8_t has_speed_tick;
    int16_t ride_s12[SB_EST_CORNERS];
    uint8_t ride_valid[SB_EST_CORNERS];
    int64_t ride_tick;
    uint8_t has_ride_tick, ride_new;
    int8_t ignition; /* -1: no OPERATION_CYCLE yet */
    int16_t cycle_number; /* -1: none yet */
    /* the outputs last reported */
    uint8_t has_output;
    uint8_t last_dtc_status[SB_N_DTC];
    uint8_t last_amber_lamp;
    /* counters */
    uint32_t operation_cycles, ticks, frames_in, frames_out;
    uint32_t errors[SB_NODE_N_ERRORS];
} sb_node_t;

/* A node around `core` (initialised by the caller: sb_core_init or a restore). */
static inline void sb_node_init(sb_node_t *n, sb_core_t *core, sb_node_send_fn send,
                                sb_node_persist_fn persist, void *ctx) {
    static const uint8_t data_ids[SB_RX_STREAMS] = {
        SB_E2E_DATA_ID_ACCEL_FL, SB_E2E_DATA_ID_ACCEL_FR, SB_E2E_DATA_ID_ACCEL_RL,
        SB_E2E_DATA_ID_ACCEL_RR, SB_E2E_DATA_ID_RIDE_HEIGHT, SB_E2E_DATA_ID_VEHICLE_SPEED,
        SB_E2E_DATA_ID_OPERATION_CYCLE};
    int k;
    sb_zero_bytes(n, sizeof *n);
    n->core = core;
    n->send = send;
    n->persist = persist;
    n->ctx = ctx;
    for (k = 0; k < SB_RX_STREAMS; k++) {
        sb_e2e_receiver_init(&n->rx[k], data_ids[k], SB_NODE_MAX_DELTA_COUNTER);
    }
    n->speed_q9_7 = -1;
    n->ignition = -1;
    n->cycle_number = -1;
}

/* x mod m in 0..m-1 for a power of two m (Python's %, also for negative ticks). */
static inline int64_t sb_node_mod_(int64_t x, int64_t m) {
    return (int64_t)((uint64_t)x & (uint64_t)(m - 1));
}

/* tick % period == 0 (Python's %, any int64 tick) for period 20 = 4 * 5 or 200 = 8 * 25,
 * without a division: |tick| must be a multiple of the power of two, and the rest a multiple
 * of the odd factor d, which holds iff (rest * d^-1 mod 2^64) <= (2^64 - 1) / d (Hacker's
 * Delight 10-17). */
static inline int sb_node_every_(int64_t tick, int64_t period) {
    uint64_t u = tick < 0 ? (uint64_t)0 - (uint64_t)tick : (uint64_t)tick;
    if (period == SB_NODE_STATUS_EVERY_TICKS) {
        return (u & 3u) == 0 && (u >> 2) * 0xCCCCCCCCCCCCCCCDull <= 0x3333333333333333ull;
    }
    return (u & 7u) == 0 && (u >> 3) * 0x8F5C28F5C28F5C29ull <= 0x0A3D70A3D70A3D70ull;
}

/* ---------------------------------------------------------------- output */

static inline void sb_node_send_(sb_node_t *n, uint32_t id, uint8_t *data, int len, int tx,
                                 uint8_t data_id) {
    sb_frame_t f;
    int k;
    sb_e2e_protect(data, len, data_id, n->tx_counter[tx]);
    n->tx_counter[tx] = (uint8_t)((n->tx_counter[tx] + 1u) & 0x0Fu);
    f.id = id;
    f.flags = 0;
    f.len = (uint8_t)len;
    for (k = 0; k < 8; k++) f.data[k] = k < len ? data[k] : 0;
    n->send(n->ctx, &f);
    n->frames_out++;
}

/* DAMPER_STATUS_<C> of corner status `s` (raw ints, STATE saturated to its 4 bits), packed by
 * cantools' function of that message. */
#define SB_NODE_DAMPER_STATUS_(lower, upper, c, s)                                         \
    do {                                                                                  \
        struct shockbench_damper_status_##lower##_t m;                                    \
        uint8_t data[8];                                                                  \
        m.crc = 0;                                                                        \
        m.counter = 0;                                                                    \
        m.state = (uint8_t)((s)->state > 15 ? 15 : (s)->state);                           \
        m.health = (s)->health_q15;                                                       \
        m.confidence = (s)->confidence_halfpct;                                           \
        m.saturation_count = (s)->saturation_count;                                       \
        m.vrel_rms = (s)->vrel_rms_q6_mmps;                                               \
        shockbench_damper_status_##lower##_pack(data, &m, sizeof data);                   \
        sb_node_send_(n, SHOCKBENCH_DAMPER_STATUS_##upper##_FRAME_ID, data,               \
                      SHOCKBENCH_DAMPER_STATUS_##upper##_LENGTH, (c),                     \
                      SB_E2E_DATA_ID_DAMPER_STATUS_##upper);                              \
    } while (0)

static inline void sb_node_send_damper_status_(sb_node_t *n) {
    const sb_corner_status_t *s = n->core->corners;
    const uint8_t *fitted = n->core->fitted; /* a corner coded as not fitted has none */
    if (fitted[0]) SB_NODE_DAMPER_STATUS_(fl, FL, 0, &s[0]);
    if (fitted[1]) SB_NODE_DAMPER_STATUS_(fr, FR, 1, &s[1]);
    if (fitted[2]) SB_NODE_DAMPER_STATUS_(rl, RL, 2, &s[2]);
    if (fitted[3]) SB_NODE_DAMPER_STATUS_(rr, RR, 3, &s[3]);
}

/* DTC_REPORT of every DTC (before 0) or of those whose status differs from before[]. */
static inline void sb_node_send_dtcs_(sb_node_t *n, const uint8_t *before) {
    uint8_t data[8];
    int i;
    for (i = 0; i < SB_N_DTC; i++) {
        struct shockbench_dtc_report_t m;
        if (before && before[i] == n->last_dtc_status[i]) continue;
        m.crc = 0;
        m.counter = 0;
        m.amber_lamp = n->last_amber_lamp ? 1u : 0u;
        m.dtc_index = (uint8_t)i;
        m.dtc_code = sb_dtc_code(i);
        m.dtc_status = n->last_dtc_status[i];
        m.dtc_total = SB_N_DTC;
        shockbench_dtc_report_pack(data, &m, sizeof data);
        sb_node_send_(n, SHOCKBENCH_DTC_REPORT_FRAME_ID, data, SHOCKBENCH_DTC_REPORT_LENGTH,
                      SB_TX_DTC_REPORT, SB_E2E_DATA_ID_DTC_REPORT);
    }
}

static inline void sb_node_persist_(sb_node_t *n) {
    if (n->persist) n->persist(n->ctx, n->core);
}

/* Send the current status of every corner and every DTC now (EcuNode.report). */
static inline void sb_node_report(sb_node_t *n) {
    if (!n->has_output) return;
    sb_node_send_damper_status_(n);
    sb_node_send_dtcs_(n, 0);
}

/* ------------------------------------------------------------------ core */

static inline int32_t sb_node_speed_at_(const sb_node_t *n, int64_t tick) {
    if (!n->has_speed_tick || tick - n->speed_tick > SB_NODE_SPEED_STALE_TICKS) return -1;
    return n->speed_q9_7;
}

static inline void sb_node_step_(sb_node_t *n, int64_t tick, const sb_node_slot_t *slot) {
    static const int16_t none[SB_EST_CORNERS] = {0, 0, 0, 0};
    int16_t body[SB_EST_CORNERS], wheel[SB_EST_CORNERS];
    uint8_t ok[SB_EST_CORNERS], fresh[SB_EST_CORNERS] = {0, 0, 0, 0};
    uint8_t before[SB_N_DTC];
    const int16_t *ride = n->ride_s12;
    const uint8_t *status = n->core->dtc.status_u8;
    int c, i, first, changed = 0;
    for (c = 0; c < SB_EST_CORNERS; c++) {
        ok[c] = (uint8_t)(slot && (slot->present >> c) & 1u);
        body[c] = ok[c] ? slot->body_q4_11[c] : 0;
        wheel[c] = ok[c] ? slot->wheel_q4_11[c] : 0;
    }
    if (!n->has_ride_tick || tick - n->ride_tick > SB_NODE_RIDE_STALE_TICKS) {
        ride = none;
    } else if (n->ride_new) {
        for (c = 0; c < SB_EST_CORNERS; c++) fresh[c] = n->ride_valid[c];
    }
    n->ride_new = 0; /* fresh once: on the first step after the frame */
    SB_NODE_CORE_STEP(n->core, body, wheel, ok, sb_node_speed_at_(n, tick), ride, fresh);
    n->ticks++;
    first = !n->has_output;
    for (i = 0; i < SB_N_DTC; i++) {
        before[i] = n->last_dtc_status[i];
        if (!first && status[i] != before[i]) changed = 1;
        n->last_dtc_status[i] = status[i];
    }
    n->last_amber_lamp = n->core->amber_lamp;
    n->has_output = 1;
    if (sb_node_every_(tick, SB_NODE_STATUS_EVERY_TICKS)) sb_node_send_damper_status_(n);
    if (first || sb_node_every_(tick, SB_NODE_DTC_EVERY_TICKS)) {
        sb_node_send_dtcs_(n, 0);
    } else if (changed) {
        sb_node_send_dtcs_(n, before);
    }
    if (first || changed) sb_node_persist_(n);
}

/* ----------------------------------------------------------- tick aligner */

static inline sb_node_slot_t *sb_node_slot_(sb_node_t *n, int64_t tick) {
    sb_node_slot_t *s = &n->slots[sb_node_mod_(tick, SB_NODE_SLOTS)];
    return s->present && s->tick == tick ? s : 0;
}

/* Release ticks in order: all of them (final), those SB_NODE_WINDOW_TICKS or more older
 * than `newest`, and complete ones (TickAligner._release, for the newest `newest`). */
static inline void sb_node_release_(sb_node_t *n, int final, int64_t newest) {
    if (!n->has_next || !n->has_newest) return;
    while (n->next_tick <= newest) {
        int64_t t = n->next_tick;
        sb_node_slot_t *s = sb_node_slot_(n, t);
        int complete = s && s->present == 0x0Fu;
        if (!(final || newest - t >= SB_NODE_WINDOW_TICKS || complete)) break;
        n->next_tick = t + 1;
        sb_node_step_(n, t, s);
        if (s) s->present = 0;
    }
}

static inline int64_t sb_node_unwrap_(const sb_node_t *n, uint16_t raw) {
    int64_t delta;
    if (!n->has_newest) return raw;
    delta = sb_node_mod_((int64_t)raw - n->newest_tick + SB_NODE_TICK_MODULO / 2,
                         SB_NODE_TICK_MODULO) - SB_NODE_TICK_MODULO / 2;
    return n->newest_tick + delta;
}

/* Step every pending tick (end of data, or the receive timeout). */
static inline void sb_node_on_idle(sb_node_t *n) {
    sb_node_release_(n, 1, n->newest_tick);
}

static inline void sb_node_add_sample_(sb_node_t *n, int corner, uint16_t raw, int16_t body,
                                       int16_t wheel) {
    int64_t tick = sb_node_unwrap_(n, raw);
    sb_node_slot_t *s;
    if (!n->has_next) {
        n->next_tick = tick;
        n->has_next = 1;
    } else if (tick < n->next_tick) {
        if (n->next_tick - tick > SB_NODE_MAX_GAP_TICKS) { /* far in the past: restarted */
            sb_node_on_idle(n);
            n->resyncs++;
            n->next_tick = tick;
            n->has_newest = 0;
        } else {
            n->late_frames++;
            return;
        }
    } else if (tick - n->next_tick > SB_NODE_MAX_GAP_TICKS) {
        sb_node_on_idle(n);
        n->resyncs++;
        n->next_tick = tick;
    }
    if (n->has_newest && tick > n->newest_tick) {
        /* what this sample releases goes first (the ticks it makes SB_NODE_WINDOW_TICKS old,
           then the complete ones before it), so that the ring holds only the window: the
           same steps in the same order as the Python's, which stores the sample first */
        sb_node_release_(n, 0, tick);
    }
    s = sb_node_slot_(n, tick);
    if (s == 0) {
        s = &n->slots[sb_node_mod_(tick, SB_NODE_SLOTS)];
        s->tick = tick;
        s->present = 0;
    } else if ((s->present >> corner) & 1u) {
        n->duplicate_frames++;
        return;
    }
    s->present = (uint8_t)(s->present | (1u << corner));
    s->body_q4_11[corner] = body;
    s->wheel_q4_11[corner] = wheel;
    if (!n->has_newest || tick > n->newest_tick) {
        n->newest_tick = tick;
        n->has_newest = 1;
    }
    sb_node_release_(n, 0, n->newest_tick);
}

/* ------------------------------------------------------------------ input */

static inline void sb_node_on_cycle_(sb_node_t *n, int ignition, int cycle_number) {
    int new_cycle = ignition && (n->ignition != 1 || cycle_number != n->cycle_number);
    if (!ignition && n->ignition == 1) {
        sb_node_on_idle(n); /* drive ended: finish its ticks and report */
        sb_node_report(n);
    }
    n->ignition = (int8_t)(ignition ? 1 : 0);
    n->cycle_number = (int16_t)cycle_number;
    if (new_cycle) {
        sb_core_start_operation_cycle(n->core);
        n->operation_cycles++;
        sb_node_persist_(n);
    }
}

/* The frame's checks before its signals are used: a data frame of the DBC length whose E2E
 * check passes. Returns 0, or 1 after counting the error. */
static inline int sb_node_refused_(sb_node_t *n, const sb_frame_t *f, int stream, int length) {
    int st;
    if (f->flags & (SB_FRAME_REMOTE | SB_FRAME_ERROR)) {
        n->errors[SB_NODE_ERR_NOT_DATA]++;
        return 1;
    }
    if (f->len != length) {
        n->errors[SB_NODE_ERR_LENGTH]++;
        return 1;
    }
    st = sb_e2e_check(&n->rx[stream], f->data, f->len);
    if (st == SB_E2E_OK) return 0;
    n->errors[st == SB_E2E_ERROR ? SB_NODE_ERR_CRC : SB_NODE_ERR_COUNTER]++;
    return 1;
}

#define SB_NODE_ACCEL_(corner_index, lower)                                                 \
    do {                                                                                  \
        struct shockbench_accel_##lower##_t m;                                            \
        if (sb_node_refused_(n, f, (corner_index), SHOCKBENCH_ACCEL_FL_LENGTH)) return;    \
        shockbench_accel_##lower##_unpack(&m, f->data, f->len);                           \
        sb_node_add_sample_(n, (corner_index), m.sample_tick, m.body_accel, m.wheel_accel); \
    } while (0)

/* One received frame (any id: the ECU's own and foreign ones are ignored). */
static inline void sb_node_on_frame(sb_node_t *n, const sb_frame_t *f) {
    n->frames_in++;
    if (f->flags & SB_FRAME_EXTENDED) return;
    switch (f->id) {
    case SHOCKBENCH_ACCEL_FL_FRAME_ID: SB_NODE_ACCEL_(0, fl); break;
    case SHOCKBENCH_ACCEL_FR_FRAME_ID: SB_NODE_ACCEL_(1, fr); break;
    case SHOCKBENCH_ACCEL_RL_FRAME_ID: SB_NODE_ACCEL_(2, rl); break;
    case SHOCKBENCH_ACCEL_RR_FRAME_ID: SB_NODE_ACCEL_(3, rr); break;
    case SHOCKBENCH_RIDE_HEIGHT_FRAME_ID: {
        struct shockbench_ride_height_t m;
        int c;
        if (sb_node_refused_(n, f, SB_RX_RIDE, SHOCKBENCH_RIDE_HEIGHT_LENGTH)) return;
        shockbench_ride_height_unpack(&m, f->data, f->len);
        n->ride_s12[0] = m.ride_height_fl;
        n->ride_s12[1] = m.ride_height_fr;
        n->ride_s12[2] = m.ride_height_rl;
        n->ride_s12[3] = m.ride_height_rr;
        for (c = 0; c < SB_EST_CORNERS; c++) {
            n->ride_valid[c] = (uint8_t)(m.sensor_status == 0
                                         && n->ride_s12[c] > SB_NODE_RIDE_RAW_MIN
                                         && n->ride_s12[c] < SB_NODE_RIDE_RAW_MAX);
        }
        n->has_ride_tick = n->has_newest;
        n->ride_tick = n->newest_tick;
        n->ride_new = 1;
        break;
    }
    case SHOCKBENCH_VEHICLE_SPEED_FRAME_ID: {
        struct shockbench_vehicle_speed_t m;
        if (sb_node_refused_(n, f, SB_RX_SPEED, SHOCKBENCH_VEHICLE_SPEED_LENGTH)) return;
        shockbench_vehicle_speed_unpack(&m, f->data, f->len);
        n->speed_q9_7 = m.speed;
        n->has_speed_tick = n->has_newest;
        n->speed_tick = n->newest_tick;
        break;
    }
    case SHOCKBENCH_OPERATION_CYCLE_FRAME_ID: {
        struct shockbench_operation_cycle_t m;
        if (sb_node_refused_(n, f, SB_RX_CYCLE, SHOCKBENCH_OPERATION_CYCLE_LENGTH)) return;
        shockbench_operation_cycle_unpack(&m, f->data, f->len);
        sb_node_on_cycle_(n, m.ignition != 0, m.cycle_number);
        break;
    }
    default: break; /* not ours to read */
    }
}

/* ClearDiagnosticInformation (index -1: all): clear, report the DTCs whose status changed,
 * persist (EcuNode.dtcs_changed after EcuCore.clear_dtcs). */
static inline void sb_node_clear_dtcs(sb_node_t *n, int index) {
    uint8_t before[SB_N_DTC];
    int i;
    sb_core_clear_dtcs(n->core, index);
    if (n->has_output) {
        for (i = 0; i < SB_N_DTC; i++) {
            before[i] = n->last_dtc_status[i];
            n->last_dtc_status[i] = n->core->dtc.status_u8[i];
        }
        n->last_amber_lamp = (uint8_t)sb_dtc_amber_lamp(&n->core->dtc);
        sb_node_send_dtcs_(n, before);
    }
    sb_node_persist_(n);
}

/* End of the process: step what is pending, send a last status, persist. */
static inline void sb_node_finish(sb_node_t *n) {
    sb_node_on_idle(n);
    sb_node_report(n);
    sb_node_persist_(n);
}

#endif /* SHOCKBENCH_NODE_H */
