"""The estimator's whole state as one line of ints, in C (`C_DUMP`, a `dump_est` function
for the tests' drivers) and in Python (`python_dump`), field for field in the same order
(tests/test_c_estimator.py, tests/test_c_core.py)."""

from __future__ import annotations

from ecu.core.estimator import DamperEstimator

C_DUMP = r"""
static void put(int64_t v) { printf("%" PRId64 " ", v); }

static void dump_est(const sb_est_t *e, const shockbench_calibration_t *cal) {
    int c, i, ax;
    for (c = 0; c < 4; c++) put(e->sat[c]);
    for (c = 0; c < 4; c++) for (i = 0; i < 6; i++) put(e->xc[c][i]);
    for (c = 0; c < 4; c++) for (i = 0; i < 4; i++) put(e->lp_x[c].state_q31[i]);
    for (c = 0; c < 4; c++) for (i = 0; i < 2; i++) put(e->xh[c][i]);
    for (c = 0; c < 4; c++) put(e->prev_body_q4_11[c]);
    for (c = 0; c < 4; c++) put(e->prev_wheel_q4_11[c]);
    for (c = 0; c < 4; c++) put(e->vdc[c]);
    for (c = 0; c < 4; c++) put(e->vhp_prev[c]);
    for (c = 0; c < 4; c++) put(e->vhat_q8v[c]);
    put(e->vshift);
    for (c = 0; c < 4; c++) put(e->vms[c]);
    for (c = 0; c < 4; c++) for (i = 0; i < 5; i++) put(e->bp_r[c][i]);
    for (c = 0; c < 4; c++) for (i = 0; i < 5; i++) put(e->bp_f[c][i]);
    for (c = 0; c < 4; c++) for (i = 0; i < 4; i++) put(e->lp_r[c].state_q31[i]);
    for (c = 0; c < 4; c++) for (i = 0; i < 4; i++) put(e->lp_f[c].state_q31[i]);
    for (ax = 0; ax < 2; ax++) for (i = 0; i < 5; i++) put(e->bp_y[ax][i]);
    for (ax = 0; ax < 2; ax++) for (i = 0; i < 4; i++) put(e->lp_y[ax].state_q31[i]);
    for (ax = 0; ax < 2; ax++) for (i = 0; i < 5; i++) put(e->bp_h[ax][i]);
    for (ax = 0; ax < 2; ax++) for (i = 0; i < 4; i++) put(e->lp_h[ax].state_q31[i]);
    for (c = 0; c < 4; c++) for (i = 0; i < 4; i++) put(e->bush_s32[c][i]);
    for (ax = 0; ax < 2; ax++) for (i = 0; i < SB_EST_TRI; i++) put(e->rr_s32[ax][i]);
    for (ax = 0; ax < 2; ax++) for (i = 0; i < SB_EST_REGRESSORS; i++) put(e->ry_s32[ax][i]);
    for (ax = 0; ax < 2; ax++) for (i = 0; i < SB_EST_REGRESSORS; i++) put(e->rs_u8[ax][i]);
    for (ax = 0; ax < 2; ax++) put(e->ys_u8[ax]);
    for (ax = 0; ax < 2; ax++) put(e->n_acc[ax]);
    for (ax = 0; ax < 2; ax++) put(e->holdoff[ax]);
    put(e->ticks);
    for (ax = 0; ax < 2; ax++) put(e->valid_ticks[ax]);
    for (c = 0; c < 4; c++) put(e->rough_hold[c]);
    for (c = 0; c < 4; c++) put(e->stop_ticks[c]);
    for (c = 0; c < 4; c++) put(e->stop_frac_q15[c]);
    for (c = 0; c < 4; c++) put(e->health_uq15[c]);
    for (c = 0; c < 4; c++) put(e->h_ema_uq15[c]);
    for (c = 0; c < 4; c++) put(e->hw_ema_uq15[c]);
    for (c = 0; c < 4; c++) put(e->spread_uq15[c]);
    for (c = 0; c < 4; c++) put(e->n_est[c]);
    for (c = 0; c < 4; c++) put(e->ms_est_kg[c]);
    for (c = 0; c < 4; c++) put(e->ms_gate_kg[c]);
    for (c = 0; c < 4; c++) put(e->rh_acc_s32[c]);
    for (c = 0; c < 4; c++) put(e->rh_n_u16[c]);
    for (c = 0; c < 4; c++) put(e->rh_held_s16[c]);
    for (c = 0; c < 4; c++) put(e->conf_halfpct[c]);
    for (c = 0; c < 4; c++) put(e->vrel_rms_q8v[c]);
    for (c = 0; c < 4; c++) put(e->verdict[c]);
    for (c = 0; c < 4; c++) put(e->state[c]);
    for (c = 0; c < 4; c++) put(sb_est_load_implausible(e, cal, c));
    for (c = 0; c < 4; c++) put(sb_est_ride_load_kg(e, cal, c));
    for (c = 0; c < 4; c++) put(sb_est_vrel_rms_raw(e, cal, c));
    for (c = 0; c < 4; c++) put(sb_est_reported_health_q15(e, c));
}

"""


def python_dump(e: DamperEstimator) -> list[int]:
    """The driver's dump, field for field, from the Python estimator."""
    out: list[int] = [s.count_u16 for s in e.sat]
    for rows in (e.xc, [f.state_q31 for f in e.lp_x], e.xh):
        out += [x for row in rows for x in row]
    out += e.prev_body_q4_11 + e.prev_wheel_q4_11 + e.vdc + e.vhp_prev + e.vhat_q8v
    out += [e.vshift] + e.vms
    for rows in (e.bp_r, e.bp_f, [f.state_q31 for f in e.lp_r], [f.state_q31 for f in e.lp_f],
                 e.bp_y, [f.state_q31 for f in e.lp_y], e.bp_h, [f.state_q31 for f in e.lp_h],
                 e.bush_s32, e.rr_s32, e.ry_s32, e.rs_u8):
        out += [x for row in rows for x in row]
    out += e.ys_u8 + e.n_acc + e.holdoff + [e.ticks] + e.valid_ticks + e.rough_hold
    out += e.stop_ticks + e.stop_frac_q15 + e.health_uq15 + e.h_ema_uq15 + e.hw_ema_uq15
    out += e.spread_uq15 + e.n_est + e.ms_est_kg + e.ms_gate_kg + e.rh_acc_s32 + e.rh_n_u16
    out += e.rh_held_s16 + e.conf_halfpct + e.vrel_rms_q8v + e.verdict + e.state
    out += [int(e.load_implausible(c)) for c in range(4)]
    out += [e.ride_load_kg(c) for c in range(4)]
    out += [e.vrel_rms_raw(c) for c in range(4)]
    out += [e.reported_health_q15(c) for c in range(4)]
    return out
