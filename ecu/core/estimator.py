"""Damper-health estimator: per-axle least squares on the body force balance (firmware).

For each axle the roll-free body acceleration ``(a_L + a_R)/2`` is explained by the strut
forces of both corners (spring, damper, friction, top-mount terms), the other axle's strut
force at nominal damping (pitch coupling) and, with ride heights, the bumpstop compression
of corners that rest near their stop. Anti-roll bar forces cancel in that sum, the
road does not appear, and the unknown sprung mass scales spring and damper coefficients
alike, so ``health = Ks * theta_D / theta_X / c0`` is independent of load. Every regressor
and the body acceleration pass the same band-pass ``L = LP * HP1**4``; the spring,
linear-damper and top-mount regressors are exact filters of the measured relative
acceleration (``X = LP HP1^2 I^2 a_rel``, differences of ``X``), only the nonlinear damper
remainder and the friction sign come from a separately integrated velocity. The damper and
friction regressors then pass the nominal top-mount bush lead-lag (the bush in series with
the damper), so the top-mount term only carries what the nominal bush gets wrong.
See docs/estimator.md for the derivation, formats and cost.
"""

from __future__ import annotations

from ecu.core.biquad import BiquadCascadeDf1Q31, BiquadCoeffsQ31
from ecu.core.calibration import N_REGRESSORS, NE_DIAG_BITS, NE_SHIFT_MIN, Calibration
from ecu.core.fixmath import (
    Q15_MAX,
    Q31_MAX,
    Q31_MIN,
    SatCounter,
    div_sat,
    hp1_cascade,
    isqrt_u64,
    rshift_round,
    sat_q31,
    sat_s64,
)
from ecu.core.linsolve import bitlen_u64, ratio_q16, shift_signed, solve_normal_q30

# Corner states (DBC DAMPER_STATUS STATE value table).
INIT = 0
LEARNING = 1
OK = 2
WORN = 3
NOT_ENOUGH_EXCITATION = 4
ROAD_TOO_ROUGH = 5
SENSOR_FAULT = 6
NO_VERDICT_LOAD = 7

N_CORNERS = 4
AXLES = ((0, 1, 2, 3), (2, 3, 0, 1))  # own L, own R, other L, other R
N_TRI = N_REGRESSORS * (N_REGRESSORS + 1) // 2


def _raise_to_load(h_q15: int, load_kg: int, ms_kg: int) -> int:
    """Health rescaled as if the corner carried `load_kg` when the load estimate `ms_kg` is
    lighter: h * load_kg / ms_kg (Q15 factor, rounded), else h unchanged. Once a second,
    off the sample path; the result saturates to u16 (unsigned Q1.15)."""
    if not 0 < ms_kg < load_kg:
        return h_q15
    f_q15 = div_sat(load_kg, ms_kg, 15, 32)
    h_q15 = (h_q15 * f_q15 + (1 << 14)) >> 15
    return 65535 if h_q15 > 65535 else h_q15


def _raise_share_to_load(h_q15: int, load_kg: int, ms_kg: int, share_q15: int) -> int:
    """Health raised by `share_q15` of the way to `load_kg` when the load estimate `ms_kg`
    is lighter: h * (1 + share * (load / ms - 1)) (Q15 factors, rounded), else h unchanged;
    share 32768 is `_raise_to_load`. The result saturates to u16."""
    if not 0 < ms_kg < load_kg:
        return h_q15
    f_q15 = div_sat(load_kg, ms_kg, 15, 32)
    f_q15 = 32768 + ((share_q15 * (f_q15 - 32768) + (1 << 14)) >> 15)
    h_q15 = (h_q15 * f_q15 + (1 << 14)) >> 15
    return 65535 if h_q15 > 65535 else h_q15


def _lower_to_load(h_q15: int, load_kg: int, ms_kg: int) -> int:
    """Health rescaled to `load_kg` when the load estimate `ms_kg` is heavier:
    h * load_kg / ms_kg (Q15 factor, rounded), else h unchanged. Only for the reported
    health: the WORN decision's health is never lowered."""
    if not 0 < load_kg < ms_kg:
        return h_q15
    return (h_q15 * div_sat(load_kg, ms_kg, 15, 32) + (1 << 14)) >> 15


def _bush(st: list[int], j: int, x: int, q30: tuple[int, int, int], sat: SatCounter) -> int:
    """Top-mount bush lead-lag, one first-order section: ``y = b0 x + b1 x1 + na1 y1`` with
    Q30 coefficients, rounded, stored saturated to int32 (counted); ``st[j]`` = x1,
    ``st[j + 1]`` = y1. Products int32 x Q30 < 2**61, their sum < 2**63."""
    y = (q30[0] * x + q30[1] * st[j] + q30[2] * st[j + 1] + (1 << 29)) >> 30
    if y > Q31_MAX or y < Q31_MIN:
        y = sat_q31(y, sat)
    st[j] = x
    st[j + 1] = y
    return y


class DamperEstimator:
    """The estimator of all four corners. ``step`` once per 200 Hz tick (ints in)."""

    def __init__(self, cal: Calibration,
                 fitted: tuple[bool, bool, bool, bool] = (True, True, True, True)) -> None:
        self.cal = cal
        # variant coding: a corner not fitted comes in at rest (EcuCore), and its partner's
        # ride load needs no ride value of it
        self.fitted = fitted
        self.sat = [SatCounter() for _ in range(N_CORNERS)]
        coeffs = BiquadCoeffsQ31((cal.lp_stage_q31,), cal.lp_post_shift)
        # X chain per corner: HP1, HP1, I, I, LP; X history.
        self.xc = [[0] * 6 for _ in range(N_CORNERS)]  # y1 xp1 y2 xp2 i1 i2
        self.lp_x = [BiquadCascadeDf1Q31(coeffs, self.sat[c]) for c in range(N_CORNERS)]
        self.xh = [[0, 0] for _ in range(N_CORNERS)]  # X[n-1], X[n-2] (before this tick)
        # previous input samples: a clipped sensor repeats its full-scale code (flat top)
        self.prev_body_q4_11 = [0] * N_CORNERS
        self.prev_wheel_q4_11 = [0] * N_CORNERS
        # Velocity estimate (remainder, friction, gating, excitation).
        self.vdc = [0] * N_CORNERS  # int64: mean * 2**vshift
        self.vhp_prev = [0] * N_CORNERS
        self.vhat_q8v = [0] * N_CORNERS
        self.vshift = cal.vel_shift_start
        self.vms = [0] * N_CORNERS  # mean of v^2 (EMA), q8v^2
        # Band-pass of the remainder and friction regressors, and of the axle body accel.
        self.bp_r = [[0] * 5 for _ in range(N_CORNERS)]
        self.bp_f = [[0] * 5 for _ in range(N_CORNERS)]
        self.lp_r = [BiquadCascadeDf1Q31(coeffs, self.sat[c]) for c in range(N_CORNERS)]
        self.lp_f = [BiquadCascadeDf1Q31(coeffs, self.sat[c]) for c in range(N_CORNERS)]
        self.bp_y = [[0] * 5 for _ in range(2)]
        self.lp_y = [BiquadCascadeDf1Q31(coeffs, self.sat[2 * a]) for a in range(2)]
        # Bumpstop hinge per axle (band-passed like every term), from the held ride values.
        self.bp_h = [[0] * 5 for _ in range(2)]
        self.lp_h = [BiquadCascadeDf1Q31(coeffs, self.sat[2 * a]) for a in range(2)]
        # Top-mount bush in series with the damper: the damper and friction regressors pass
        # the nominal bush lead-lag (first order, Q30); per corner x[n-1], y[n-1] of each.
        self.bush_s32 = [[0, 0, 0, 0] for _ in range(N_CORNERS)]  # damper x1 y1, friction x1 y1
        # Normal equations per axle, scaled to int32 words: rr_s32 (upper triangle, row by
        # row) holds sum(phi_i phi_j) * 2**-(s_i + s_j), ry_s32 sum(phi_i y) * 2**-(s_i + s_y),
        # with the regressor shifts s_i in rs_u8 and s_y in ys_u8 (see _renormalise).
        self.rr_s32 = [[0] * N_TRI for _ in range(2)]
        self.ry_s32 = [[0] * N_REGRESSORS for _ in range(2)]
        self.rs_u8 = [[NE_SHIFT_MIN] * N_REGRESSORS for _ in range(2)]
        self.ys_u8 = [NE_SHIFT_MIN, NE_SHIFT_MIN]
        self.n_acc = [0, 0]  # accumulated samples since the last solve
        self.holdoff = [cal.warmup_ticks, cal.warmup_ticks]
        self.ticks = 0
        self.valid_ticks = [0, 0]  # accumulated (gated-in) ticks, saturating
        self.rough_hold = [0] * N_CORNERS
        self.stop_ticks = [0] * N_CORNERS  # near-stop ticks in the current solve period
        self.stop_frac_q15 = [0] * N_CORNERS  # EMA of the near-stop fraction per period
        # Per corner results.
        self.health_uq15 = [0] * N_CORNERS
        self.h_ema_uq15 = [0] * N_CORNERS
        self.hw_ema_uq15 = [0] * N_CORNERS  # smoothed health for the WORN decision
        self.spread_uq15 = [Q15_MAX] * N_CORNERS
        self.n_est = [0] * N_CORNERS
        self.ms_est_kg = [0] * N_CORNERS
        self.ms_gate_kg = [0] * N_CORNERS  # smoothed load estimate used by the stop gate
        # Ride height (optional input): mean * 2**rh_ema_shift while the suspension moves,
        # and the number of values in it (saturating).
        self.rh_acc_s32 = [0] * N_CORNERS
        self.rh_n_u16 = [0] * N_CORNERS
        self.rh_held_s16 = [0] * N_CORNERS  # the last ride value (raw), for the hinge
        # the ride values of a corner may be used (ride load, stop position, hinge); EcuCore
        # sets it from the ride-height plausibility monitor every tick
        self.ride_trusted = [True] * N_CORNERS
        self.conf_halfpct = [0] * N_CORNERS
        self.vrel_rms_q8v = [0] * N_CORNERS
        self.verdict = [LEARNING] * N_CORNERS
        self.state = [INIT] * N_CORNERS
        # Reciprocals for the confidence (computed once, off the sample path).
        self._period_recip_q23 = div_sat(1, cal.solve_period_ticks, 23, 32)
        self._conf_data_q30 = div_sat(1, max(1, cal.conf_ticks_full), 30, 32)
        self._conf_spread_q30 = div_sat(1, max(1, cal.conf_spread_ref_q15), 30, 32)
        self._fade_recip_q16 = div_sat(1, cal.rh_jack_fade_raw, 16, 32)

    # ------------------------------------------------------------------ per sample
    def step(self, body_q4_11: tuple[int, ...], wheel_q4_11: tuple[int, ...],
             ok: tuple[bool, ...], ride_s12: tuple[int, ...] = (0, 0, 0, 0),
             ride_fresh: tuple[bool, ...] = (False, False, False, False)) -> None:
        """One tick. Formats: inputs int16 counts (ride height s12, 0.05 mm, only where
        ``ride_fresh``); state int32 (the normal equations too), products and a few sums
        int64."""
        cal = self.cal
        k = cal.bp_shift
        half = 1 << (k - 1)
        ins = cal.in_shift
        self.ticks += 1
        if self.vshift < cal.vel_shift_final and self.ticks % cal.vel_gear_ticks == 0:
            self.vshift += 1
            # the mean tracker holds mean * 2**shift: rescale so the mean is unchanged
            for c in range(N_CORNERS):
                self.vdc[c] = sat_s64(self.vdc[c] << 1, self.sat[c])
        vk = self.vshift
        vhalf = 1 << (vk - 1)
        clipw = cal.wheel_clip_raw
        clipb = cal.body_clip_raw
        flatc = cal.flat_clip_min_raw
        # Bumpstop hinge of each axle from the ride values held before this tick (so it is
        # aligned with X[n-1], like the spring term): compression beyond the contact of
        # the corners resting near their stop.
        hinge = [0, 0]
        for ax in range(2):
            cl, cr = AXLES[ax][0], AXLES[ax][1]
            hin = self._hinge_raw(cl) + self._hinge_raw(cr)
            hinge[ax] = self.lp_h[ax].process_q31(
                hp1_cascade(self.bp_h[ax], 4, hin * cal.rh_hinge_q8x_per_raw, k, half,
                            self.sat[cl]))
        gate = [False, False, False, False]
        stop = [False, False, False, False]
        xr = [0] * N_CORNERS
        vr = [0] * N_CORNERS
        ar = [0] * N_CORNERS
        dr = [0] * N_CORNERS
        fr = [0] * N_CORNERS
        rem_v = cal.rem_v_q8v
        nrem = len(rem_v)
        bush = (cal.bush_b0_q30, cal.bush_b1_q30, cal.bush_na1_q30)
        for c in range(N_CORNERS):
            sat = self.sat[c]
            b = body_q4_11[c]
            w = wheel_q4_11[c]
            if not ok[c]:
                gate[c] = True
            flat = ok[c] and ((w == self.prev_wheel_q4_11[c] and (w >= flatc or w <= -flatc))
                              or (b == self.prev_body_q4_11[c] and (b >= flatc or b <= -flatc)))
            self.prev_body_q4_11[c] = b
            self.prev_wheel_q4_11[c] = w
            if w >= clipw or w <= -clipw or b >= clipb or b <= -clipb or flat:
                gate[c] = True
                self.rough_hold[c] = cal.rough_ticks_hold
            elif self.rough_hold[c]:
                self.rough_hold[c] -= 1
            a = (w - b) << ins  # Q8c, < 2**25
            # --- exact chain: X = LP HP1 HP1 I I a_rel
            st = self.xc[c]
            y1 = st[0] - ((st[0] + half) >> k) + a - st[1]
            st[1] = a
            y2 = st[2] - ((st[2] + half) >> k) + y1 - st[3]
            st[3] = y1
            i1 = st[4] - ((st[4] + half) >> k) + y2
            i2 = st[5] - ((st[5] + half) >> k) + i1
            if not (Q31_MIN <= y1 <= Q31_MAX and Q31_MIN <= y2 <= Q31_MAX
                    and Q31_MIN <= i1 <= Q31_MAX and Q31_MIN <= i2 <= Q31_MAX):
                y1, y2, i1, i2 = (sat_q31(y1, sat), sat_q31(y2, sat), sat_q31(i1, sat),
                                  sat_q31(i2, sat))
            st[0] = y1
            st[2] = y2
            st[4] = i1
            st[5] = i2
            x0 = self.lp_x[c].process_q31(i2)
            h = self.xh[c]
            x1 = h[0]
            x2 = h[1]
            h[1] = x1
            h[0] = x0
            xr[c] = x1
            vr[c] = (x0 - x2) >> 1
            ar[c] = x0 - 2 * x1 + x2
            # --- velocity estimate: double high-pass, trapezoidal integration
            # mean of a_rel, held as mean * 2**vk (int64) so no dead band at long shifts
            dcacc = self.vdc[c]
            dcacc = dcacc + a - ((dcacc + vhalf) >> vk)
            self.vdc[c] = dcacc
            ahp = a - ((dcacc + vhalf) >> vk)
            v = self.vhat_q8v[c]
            v = v - ((v + vhalf) >> vk) + ((ahp + self.vhp_prev[c]) >> 1)
            self.vhp_prev[c] = ahp
            if v > Q31_MAX or v < Q31_MIN:
                v = sat_q31(v, sat)
            self.vhat_q8v[c] = v
            ms = self.vms[c]
            self.vms[c] = ms + ((v * v - ms) >> cal.vrel_rms_shift)
            # Ride height: averaged only while the suspension moves (strut friction
            # broken), so a standstill's friction hysteresis does not enter the load.
            if ride_fresh[c]:
                self.rh_held_s16[c] = ride_s12[c]
                if self.vrel_rms_q8v[c] >= cal.vrel_min_q8v:
                    self._ride(c, ride_s12[c])
            # Stop proximity: dynamic compression plus the static shift from the load.
            # The load estimate shifts the gate only once it is settled, and never below
            # the design position, so an early low-confidence estimate cannot lock the
            # axle out: the gate drops a few samples around each near-contact only
            # (stop_holdoff_ticks), the regression keeps learning and corrects the load.
            stat = 0
            if self.n_est[c] >= cal.load_gate_min_est:
                dm = self.ms_gate_kg[c] - cal.ms_design_kg[c]
                if dm > 0:
                    stat = dm * cal.travel_per_kg_q8x[c]
            # dynamic compression from the exact chain (band-passed X, q8x)
            if x0 + stat > cal.stop_gate_travel_q8x[c] - cal.stop_margin_q8x:
                stop[c] = True
                self.stop_ticks[c] += 1
            # --- remainder R(v) (table) and friction sign, each through L
            if v >= 0:
                av = v
                vals = cal.rem_comp_q8v
                slopes = cal.rem_slope_comp_q16
            else:
                av = -v
                vals = cal.rem_reb_q8v
                slopes = cal.rem_slope_reb_q16
            j = 1
            while j < nrem and rem_v[j] <= av:
                j += 1
            j -= 1
            rv = vals[j] + ((av - rem_v[j]) * slopes[j] >> 16)
            if v < 0:
                rv = -rv
            rbp = self.lp_r[c].process_q31(hp1_cascade(self.bp_r[c], 4, rv, k, half, sat))
            fv = (v * cal.fric_gain_q16) >> 16
            if fv > 16384:
                fv = 16384
            elif fv < -16384:
                fv = -16384
            fbp = self.lp_f[c].process_q31(hp1_cascade(self.bp_f[c], 4, fv, k, half, sat))
            d = vr[c] + rbp
            if d > Q31_MAX or d < Q31_MIN:
                d = sat_q31(d, sat)
            bs = self.bush_s32[c]
            dr[c] = _bush(bs, 0, d, bush, sat)
            fr[c] = _bush(bs, 2, fbp, bush, sat)
        # --- axles: body acceleration, gating, normal equations
        sx = cal.reg_shift_x
        sd = cal.reg_shift_d
        sf = cal.reg_shift_f
        sa = cal.reg_shift_a
        lim = cal.reg_limit
        for ax in range(2):
            cl, cr, ol, orr = AXLES[ax]
            yb = ((body_q4_11[cl] + body_q4_11[cr]) << ins) >> 1
            yv = self.lp_y[ax].process_q31(hp1_cascade(self.bp_y[ax], 4, yb, k, half,
                                                        self.sat[cl]))
            if gate[cl] or gate[cr]:
                self.holdoff[ax] = max(self.holdoff[ax], cal.holdoff_ticks)
            elif stop[cl] or stop[cr]:
                self.holdoff[ax] = max(self.holdoff[ax], cal.stop_holdoff_ticks)
            if self.holdoff[ax] > 0:
                self.holdoff[ax] -= 1
            else:
                # pitch coupling: the other axle's strut force at nominal damping
                cpl = ((xr[ol] + xr[orr]) >> (sx + 1)) + (
                    ((dr[ol] + dr[orr]) >> (sd + 1)) * cal.cpl_d_gain_q16[ax] >> 16)
                phi = [xr[cl] >> sx, xr[cr] >> sx, dr[cl] >> sd, dr[cr] >> sd,
                       fr[cl] >> sf, fr[cr] >> sf, ar[cl] >> sa, ar[cr] >> sa,
                       cpl, hinge[ax] >> sx]
                for i in range(N_REGRESSORS):
                    p = phi[i]
                    if p > lim or p < -lim:
                        phi[i] = lim if p > 0 else -lim
                        self.sat[cl].hit()
                if yv > lim or yv < -lim:
                    yv = lim if yv > 0 else -lim
                    self.sat[cl].hit()
                self._accumulate(ax, phi, yv)
                self.n_acc[ax] += 1
                if self.valid_ticks[ax] < 0x7FFFFFFF:
                    self.valid_ticks[ax] += 1
            if self.ticks % cal.solve_period_ticks == ax * (cal.solve_period_ticks >> 1):
                self._solve(ax)
        self._update_states()

    def _accumulate(self, ax: int, phi: list[int], yv: int) -> None:
        """Add one sample (regressors and body acceleration, each within +-reg_limit) to
        the axle's scaled normal equations: each product (< 2**43, int64) is rounded to its
        word's scale 2**(s_i + s_j). One solve period adds less than 2**30 to any word
        (Calibration checks period x reg_limit**2 x 2**-(2 NE_SHIFT_MIN) < 2**30) and
        `_renormalise` leaves every word below 2**27, so no int32 word can overflow."""
        rr = self.rr_s32[ax]
        ry = self.ry_s32[ax]
        rs = self.rs_u8[ax]
        ys = self.ys_u8[ax]
        t = 0
        for i in range(N_REGRESSORS):
            p = phi[i]
            si = rs[i]
            sh = si + ys
            ry[i] += (p * yv + (1 << (sh - 1))) >> sh
            for j in range(i, N_REGRESSORS):
                sh = si + rs[j]
                rr[t] += (p * phi[j] + (1 << (sh - 1))) >> sh
                t += 1

    def _ride(self, c: int, r_s12: int) -> None:
        """Ride-height EMA, 2**-rh_ema_shift per value after a fast start (1/2, 1/4, ...
        while few values are in), held as mean * 2**rh_ema_shift (|mean| < 2**12). Each
        value first loses the damper jacking at the current relative-velocity rms: the
        mean extra compression that the rebound-heavy nominal damper pulls the corner down
        by while driving (a table of its mean force in cN, per corner to raw counts),
        faded out towards the bumpstop contact."""
        cal = self.cal
        k = cal.rh_ema_shift
        n = self.rh_n_u16[c]
        sv = self.vrel_rms_q8v[c]
        jv = cal.rh_jack_v_q8v
        j = 1
        while j < len(jv) and jv[j] <= sv:
            j += 1
        j -= 1
        f_cn = cal.rh_jack_force_cn[j] + ((sv - jv[j]) * cal.rh_jack_slope_q24[j] >> 24)
        jack_raw = (f_cn * cal.rh_raw_per_cn_q16[c] + (1 << 15)) >> 16
        # Near the stop its contacts push back: the correction fades out over the last
        # rh_jack_fade_raw of mean travel before rh_contact_raw.
        p = r_s12 if n == 0 else self._rh_mean_raw(c)
        room = cal.rh_contact_raw[c] - p
        if room <= 0:
            jack_raw = 0
        elif room < cal.rh_jack_fade_raw:
            jack_raw = (jack_raw * room * self._fade_recip_q16 + (1 << 15)) >> 16
        x = (r_s12 - jack_raw) << k
        if n == 0:
            acc = x
        else:
            s = 1
            while s < k and (1 << s) <= n:
                s += 1
            acc = self.rh_acc_s32[c]
            acc += (x - acc + (1 << (s - 1))) >> s
        self.rh_acc_s32[c] = acc
        if n < 0xFFFF:
            self.rh_n_u16[c] = n + 1

    def forget_ride(self, c: int) -> None:
        """Drop what corner ``c`` averaged of its ride heights (its sensor failed a
        plausibility window): no ride load and no hinge until new values come in."""
        self.rh_acc_s32[c] = 0
        self.rh_n_u16[c] = 0
        self.rh_held_s16[c] = 0

    def _hinge_raw(self, c: int) -> int:
        """The held ride value's compression beyond the stop's first contact (raw, >= 0),
        for a corner whose settled ride mean lies within rh_hinge_near_raw of that contact
        or beyond it; else 0 (a corner far from its stop has no hinge term)."""
        cal = self.cal
        if not self._rh_ready(c):
            return 0
        contact = cal.rh_contact_raw[c]
        if contact - self._rh_mean_raw(c) >= cal.rh_hinge_near_raw:
            return 0
        d = self.rh_held_s16[c] - contact
        return d if d > 0 else 0

    def _rh_settled_at(self, c: int, limit_raw: int) -> bool:
        """The settled ride mean of corner ``c`` (rh_min_samples values) is >= limit_raw."""
        return self._rh_ready(c) and self._rh_mean_raw(c) >= limit_raw

    def _rh_ready(self, c: int) -> bool:
        """Corner ``c``'s ride mean may be used: trusted, and rh_min_samples values in."""
        return self.ride_trusted[c] and self.rh_n_u16[c] >= self.cal.rh_min_samples

    def _rh_past_load_range(self, c: int) -> bool:
        """The settled ride mean of corner ``c`` lies at or beyond rh_max_raw: in the stop's
        transition or on it, where the ride height gives no load."""
        return self._rh_settled_at(c, self.cal.rh_max_raw[c])

    def _rh_on_stop(self, c: int) -> bool:
        """The settled ride mean of corner ``c`` lies at or beyond the stop's first contact."""
        return self._rh_settled_at(c, self.cal.rh_contact_raw[c])

    def _rh_mean_raw(self, c: int) -> int:
        """The ride-height mean (raw counts, rounded) of corner ``c``."""
        return rshift_round(self.rh_acc_s32[c], self.cal.rh_ema_shift)

    def ride_load_kg(self, c: int) -> int:
        """The corner load the ride height gives, where the WORN references may use it:
        `ride_static_load_kg`, or 0 when it is lighter than a clean load estimate allows
        (stiffening only lowers that estimate, so a ride height reading much lighter than
        it points at the sensor)."""
        return self._ride_load_trusted(c, self.ride_static_load_kg(c))

    def _ride_load_trusted(self, c: int, m: int) -> int:
        """`m` (a static ride load of corner ``c``), or 0 when it is lighter than a clean
        load estimate allows."""
        ms = self.ms_est_kg[c]
        if m and ms >= self.cal.ms_min_kg[c] and (m << 15) < ms * self.cal.rh_vs_est_min_q15:
            return 0
        return m

    def ride_static_load_kg(self, c: int) -> int:
        """The corner load the ride height gives through the nominal static curve (spring,
        plus the soft bumpstop stage beyond rh_contact_raw), or 0 when it is not usable (too
        few values, travel at or beyond rh_max_raw, below ms_min_kg, or implausible against
        the other corner of the axle, where that one is fitted)."""
        cal = self.cal
        p = c ^ 1  # the axle partner
        partner = self.fitted[p]
        if not self._rh_ready(c) or (partner and not self._rh_ready(p)):
            return 0
        x = self._rh_mean_raw(c)
        if x >= cal.rh_max_raw[c]:
            return 0
        if partner:
            dx = x - self._rh_mean_raw(p)
            if dx > cal.rh_lr_max_raw or -dx > cal.rh_lr_max_raw:
                return 0
        m = cal.ms_design_kg[c] + ((x * cal.rh_kg_per_raw_q16[c] + (1 << 15)) >> 16)
        d = x - cal.rh_contact_raw[c]
        if d > 0:
            m += (d * cal.rh_stop_kg_per_raw_q16[c] + (1 << 15)) >> 16
        if m < cal.ms_min_kg[c] or m > 0x7FFF:
            return 0
        return m

    # ------------------------------------------------------------------ once per second
    def _forget(self, ax: int) -> None:
        """Block forgetting R -= R * 2**-forget_shift (rounded) of the axle's normal
        equations, then `_renormalise`."""
        kf = self.cal.forget_shift
        rr = self.rr_s32[ax]
        ry = self.ry_s32[ax]
        for t in range(N_TRI):
            v = rr[t]
            rr[t] = v - rshift_round(v, kf)
        for i in range(N_REGRESSORS):
            v = ry[i]
            ry[i] = v - rshift_round(v, kf)
        self._renormalise(ax)

    def _renormalise(self, ax: int) -> None:
        """Rescale the axle's int32 normal equations after forgetting, so that every
        diagonal word is below 2**NE_DIAG_BITS and, where there is room, within a factor 4
        of it (shifts of whole bits, >= NE_SHIFT_MIN).

        Each regressor shift s_i moves by d_i = ceil((b_i - NE_DIAG_BITS) / 2) (b_i the
        diagonal's bit length) when the diagonal is too long, or by -floor((NE_DIAG_BITS -
        b_i) / 2) when it has 2 bits or more to spare; entry (i, j) is shifted by d_i +
        d_j (right with rounding, or left, exact). Off-diagonal words stay below the
        diagonals' bound (Cauchy-Schwarz). The shift of y follows the longest ry word
        after the regressor shifts, by whole bits. Bounded: 65 shifts per axle."""
        rr = self.rr_s32[ax]
        ry = self.ry_s32[ax]
        rs = self.rs_u8[ax]
        sat = self.sat[AXLES[ax][0]]
        d = [0] * N_REGRESSORS
        t = 0
        for i in range(N_REGRESSORS):
            b = bitlen_u64(rr[t])  # a diagonal word is >= 0 (a sum of rounded squares)
            if b > NE_DIAG_BITS:
                d[i] = (b - NE_DIAG_BITS + 1) >> 1
            elif b <= NE_DIAG_BITS - 2:
                d[i] = -((NE_DIAG_BITS - b) >> 1)
                if rs[i] + d[i] < NE_SHIFT_MIN:
                    d[i] = NE_SHIFT_MIN - rs[i]
            t += N_REGRESSORS - i
        m = 0
        for i in range(N_REGRESSORS):
            v = ry[i]
            b = bitlen_u64(-v if v < 0 else v) - d[i]
            m = b if b > m else m
        ys = self.ys_u8[ax]
        dy = 0
        if m > NE_DIAG_BITS:
            dy = m - NE_DIAG_BITS
        elif m < NE_DIAG_BITS - 2:
            dy = m - NE_DIAG_BITS + 1
            if ys + dy < NE_SHIFT_MIN:
                dy = NE_SHIFT_MIN - ys
        t = 0
        for i in range(N_REGRESSORS):
            for j in range(i, N_REGRESSORS):
                rr[t] = shift_signed(rr[t], d[i] + d[j], sat)
                t += 1
            ry[i] = shift_signed(ry[i], d[i] + dy, sat)
            rs[i] += d[i]
        self.ys_u8[ax] = ys + dy

    def _theta(self, ax: int, sat: SatCounter) -> tuple[list[int], list[int], int]:
        """The axle's least-squares solution of its scaled normal equations, in unscaled
        units: ``theta_i = th[i] * 2**(e_r - e[i] - 30)`` (`solve_normal_q30`, whose
        exponents are moved by the regressor shifts s_i and the shift of y)."""
        th, e, e_r = solve_normal_q30(self.rr_s32[ax], self.ry_s32[ax], N_REGRESSORS,
                                      self.cal.ridge_q30, sat)
        rs = self.rs_u8[ax]
        return th, [e[i] + rs[i] for i in range(N_REGRESSORS)], e_r + self.ys_u8[ax]

    def _solve(self, ax: int) -> None:
        """Forget, solve, update health/load/confidence of the axle's two corners."""
        cal = self.cal
        cl, cr = AXLES[ax][0], AXLES[ax][1]
        sat = self.sat[cl]
        self._forget(ax)
        n_new = self.n_acc[ax]
        self.n_acc[ax] = 0
        for c in (cl, cr):
            # fraction of the period near the stop (Q15), EMA over ~8 periods
            f_q15 = (self.stop_ticks[c] * self._period_recip_q23) >> 8
            self.stop_ticks[c] = 0
            self.stop_frac_q15[c] += (f_q15 - self.stop_frac_q15[c]) >> 3
        for c in (cl, cr):
            ms = self.vms[c]
            self.vrel_rms_q8v[c] = isqrt_u64(ms if ms > 0 else 0)
        if n_new == 0:
            # The whole period was dropped (stop gate, clips or missing frames). If the
            # static shift of the gate's load did it, the load cannot be re-estimated while
            # the gate stays shut: relax the gate's load towards the design load, so a
            # wrong load (a noise-only solve at a standstill, a load that changed) cannot
            # lock the axle out. A truly heavy corner reads heavy again once data flows.
            for c in (cl, cr):
                dm = self.ms_gate_kg[c] - cal.ms_design_kg[c]
                if dm > 0:
                    self.ms_gate_kg[c] -= (dm + 7) >> 3
            return
        if self.valid_ticks[ax] < cal.solve_period_ticks:
            return
        th, e, e_r = self._theta(ax, sat)
        for side, c in ((0, cl), (1, cr)):
            ix = side
            idd = 2 + side
            if th[ix] <= 0:
                continue  # no spring term yet: nothing to normalise by
            ratio = ratio_q16(th[idd], th[ix], e[ix] - e[idd], self.sat[c])
            hq = (ratio * cal.health_gain_q16[c] + (1 << 16)) >> 17
            hq = 0 if hq < 0 else (65535 if hq > 65535 else hq)
            ms_q4 = ratio_q16(cal.ms_gain_q16[c], th[ix], 30 + e[ix] - e_r - 28, self.sat[c])
            ms_kg = (ms_q4 + 8) >> 4 if ms_q4 > 0 else 0
            ms_kg = ms_kg if ms_kg < 0x7FFF else 0x7FFF
            self.ms_est_kg[c] = ms_kg
            # Stiffening correction: bumpstop contacts and friction stick inflate the
            # spring coefficient, which lowers the load estimate and h by the same factor.
            # A load below the lightest plausible corner load is such a contamination: h
            # is raised by at least floor / ms_est, so it can only err towards "healthy".
            # The WORN decision uses a stronger rescaling (to ms_worn_ref_kg): a corner
            # judged worn must be worn even at that load, so a heavy, stiffened corner
            # can read low but never "service damper" (a false alarm is worse than none).
            # A load below ms_min_kg (stiffened on its stop) is judged against a reference
            # that covers the heaviest corner (ms_worn_ref_stiff_kg), and only for WORN.
            # A ride-height load, where usable, replaces the floor and both references.
            ref = cal.ms_worn_ref_kg[c] if ms_kg >= cal.ms_min_kg[c] else (
                cal.ms_worn_ref_stiff_kg[c])
            floor = cal.ms_floor_kg[c]
            m_static = self.ride_static_load_kg(c)
            m_rh = self._ride_load_trusted(c, m_static)
            if m_rh:
                floor = (m_rh * cal.rh_floor_q15 + (1 << 14)) >> 15
                ref = (m_rh * cal.rh_ref_q15 + (1 << 14)) >> 15
            elif self._rh_on_stop(c) and ref < cal.ms_worn_ref_stiff_kg[c]:
                # resting on the soft stop (its rate is the least known part of the curve):
                # heavy, by an unknown amount. The hinge cleans the spring term, so the load
                # estimate no longer reads light there; WORN is judged at the heaviest load
                ref = cal.ms_worn_ref_stiff_kg[c]
            if m_rh and self.stop_frac_q15[c] <= cal.rough_stop_frac_q15:
                # the ride load is the corner's load; what stiffens the spring term also
                # adds to the damper term, so h is raised by part of the load's factor
                hw = _raise_share_to_load(hq, ref, ms_kg, cal.rh_ref_share_q15)
            else:
                hw = _raise_to_load(hq, ref, ms_kg)
            hq = _raise_to_load(hq, floor, ms_kg)
            # Sensor noise in the spring regressor shrinks theta_X, so the load estimate and
            # h read high together: with a ride-height load, the reported h comes down by
            # the same factor, also where the references distrust that load (however much
            # lighter it reads). It stays <= hw, so the WORN decision is unchanged.
            hq = _lower_to_load(hq, m_static, ms_kg)
            self.health_uq15[c] = hq
            if self.n_est[c] == 0:
                self.ms_gate_kg[c] = ms_kg
            else:
                self.ms_gate_kg[c] += (ms_kg - self.ms_gate_kg[c]) >> 3
            if self.n_est[c] == 0:
                self.h_ema_uq15[c] = hq
                self.hw_ema_uq15[c] = hw
            else:
                ke = cal.h_ema_shift
                self.hw_ema_uq15[c] += (hw - self.hw_ema_uq15[c]) >> ke
                self.h_ema_uq15[c] += (hq - self.h_ema_uq15[c]) >> ke
                dev = hq - self.h_ema_uq15[c]
                dev = -dev if dev < 0 else dev
                self.spread_uq15[c] += (dev - self.spread_uq15[c]) >> 3
            if self.n_est[c] < 0x7FFF:
                self.n_est[c] += 1
            # Confidence = data fraction x (1 - spread / reference), in 0.5 % steps.
            vt = self.valid_ticks[ax]
            vt = vt if vt < cal.conf_ticks_full else cal.conf_ticks_full
            data_q15 = (vt * self._conf_data_q30) >> 15
            sp = self.spread_uq15[c] * self._conf_spread_q30 >> 15
            sp_q15 = 32768 - sp if sp < 32768 else 0
            self.conf_halfpct[c] = (data_q15 * sp_q15 * 200) >> 30

    def _update_states(self) -> None:
        cal = self.cal
        for c in range(N_CORNERS):
            sf = self.stop_frac_q15[c]
            rough = self.rough_hold[c] or sf > cal.rough_stop_frac_q15
            load_out = self._load_out(c)
            if self.ticks < cal.warmup_ticks:
                s = INIT
            elif rough:
                # clipped sensors, or the stop is reached so often that the spring-damper
                # model does not hold: no verdict rather than a wrong one. Below
                # rough_worn_stop_frac_q15 (no clip), contacts bias h low but a clearly
                # worn damper still reads below worn_rough_q15: WORN or no verdict (the
                # verdict memory is left as it was).
                w = cal.worn_rough_q15
                s = WORN if (not self.rough_hold[c] and sf <= cal.rough_worn_stop_frac_q15
                             and not load_out and self.vrel_rms_q8v[c] >= cal.vrel_min_q8v
                             and self.conf_halfpct[c] >= cal.conf_min_halfpct
                             and self.h_ema_uq15[c] < w and self.hw_ema_uq15[c] < w) else (
                    ROAD_TOO_ROUGH)
            elif load_out:
                s = NO_VERDICT_LOAD
            elif self.vrel_rms_q8v[c] < cal.vrel_min_q8v:
                s = NOT_ENOUGH_EXCITATION
            elif self.conf_halfpct[c] < cal.conf_min_halfpct:
                s = LEARNING
            else:
                h = self.h_ema_uq15[c]
                v = self.verdict[c]
                if h < cal.worn_q15 and self.hw_ema_uq15[c] < cal.worn_q15:
                    v = WORN
                elif h > cal.ok_q15:
                    v = OK
                elif v not in (OK, WORN):
                    v = OK
                elif v == WORN and self.hw_ema_uq15[c] > cal.ok_q15:
                    v = OK
                self.verdict[c] = v
                s = v
                if v != WORN and (self.ms_est_kg[c] < cal.ms_min_kg[c]
                                  or self._rh_past_load_range(c)):
                    # stiffened, or resting at its stop (where hinge and spring terms can
                    # hardly be told apart): a worn verdict or none, never OK
                    s = NO_VERDICT_LOAD
            self.state[c] = s

    def _load_out(self, c: int) -> bool:
        """The load estimate of corner ``c`` lies outside the calibrated range."""
        cal = self.cal
        return bool(self.n_est[c]) and (self.ms_est_kg[c] < cal.ms_stiff_min_kg[c]
                                        or self.ms_est_kg[c] > cal.ms_max_kg[c])

    def load_implausible(self, c: int) -> bool:
        """NO_VERDICT_LOAD for a load fault: out of range, or reading light on a corner
        whose ride height does not explain it (a corner at its stop reads light by physics).
        A trusted ride load inside the calibrated range is no load fault: the estimate is
        stiffened (strut friction, stop contacts), the car's load is not wrong."""
        if self.state[c] != NO_VERDICT_LOAD:
            return False
        m = self.ride_load_kg(c)
        if m and m <= self.cal.ms_max_kg[c]:
            return False
        return self._load_out(c) or not self._rh_past_load_range(c)

    # ------------------------------------------------------------------ outputs
    def vrel_rms_raw(self, c: int) -> int:
        """VREL_RMS signal raw value (1/64 mm/s), saturated to 16 bits."""
        v = (self.vrel_rms_q8v[c] * self.cal.vrel_out_gain_q16) >> 16
        return v if v < 0xFFFF else 0xFFFF

    def reported_health_q15(self, c: int) -> int:
        """HEALTH signal: the smoothed estimate (Q1.15 unsigned, 0 before the first solve)."""
        h = self.h_ema_uq15[c]
        return 0 if h < 0 else (0xFFFF if h > 0xFFFF else h)
