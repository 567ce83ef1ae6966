"""Float reference of the damper-health estimator (numpy / scipy), for tests and evaluation.

The same algorithm as `ecu.core.estimator.DamperEstimator`, written independently in
floating point: the linear filters are `scipy.signal.lfilter` runs over the whole log, the
normal equations are numpy outer products per solve period, the solve is
`numpy.linalg.solve`. Only the gate (it depends on the running load estimate) and the
velocity estimate's gear-shifted corner are stepped sample by sample. The calibration is
the integer one, read as real numbers (coefficient = word * 2**-fraction_bits), so the two
implementations differ only by the integer rounding. Never imported by ecu/core.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

from ecu.core.calibration import N_REGRESSORS, Calibration

N_CORNERS = 4
AXLES = ((0, 1, 2, 3), (2, 3, 0, 1))
# State values (DBC DAMPER_STATUS STATE), as in ecu.core.estimator.
INIT, LEARNING, OK, WORN, NOT_ENOUGH_EXCITATION, ROAD_TOO_ROUGH, SENSOR_FAULT, \
    NO_VERDICT_LOAD = range(8)


@dataclass(frozen=True)
class ReferenceResult:
    """Per solve period (1 s) and corner: the estimates after the period's last tick."""

    tick: np.ndarray  # (n_periods,) tick count at the end of each period
    health: np.ndarray  # (n_periods, 4) smoothed health (fraction of nominal), nan before
    load_kg: np.ndarray  # (n_periods, 4) latest load estimate, nan before
    confidence: np.ndarray  # (n_periods, 4) 0..1
    state: np.ndarray  # (n_periods, 4) state values


def _hp1(x: np.ndarray, k: int) -> np.ndarray:
    p = 1.0 - 2.0 ** -k
    return signal.lfilter([1.0, -1.0], [1.0, -p], x)


def _leaky(x: np.ndarray, k: int) -> np.ndarray:
    p = 1.0 - 2.0 ** -k
    return signal.lfilter([1.0], [1.0, -p], x)


class FloatEstimator:
    """Runs a whole log (counts arrays, shape (n, 4), order FL FR RL RR) in float."""

    def __init__(self, cal: Calibration) -> None:
        self.cal = cal
        sc = 2.0 ** -(31 - cal.lp_post_shift)
        b0, b1, b2, na1, na2 = (w * sc for w in cal.lp_stage_q31)
        self._lp = (np.array([b0, b1, b2]), np.array([1.0, -na1, -na2]))

    # -------------------------------------------------------------- linear filters
    def _lpf(self, x: np.ndarray) -> np.ndarray:
        return signal.lfilter(self._lp[0], self._lp[1], x)

    def _band(self, x: np.ndarray) -> np.ndarray:
        """L = LP * HP1**4, the filter every term passes."""
        k = self.cal.bp_shift
        for _ in range(4):
            x = _hp1(x, k)
        return self._lpf(x)

    def _bush(self, x: np.ndarray) -> np.ndarray:
        """The top-mount lead-lag y = b0 x + b1 x[n-1] - a1 y[n-1] (the Q30 words as reals)."""
        s = 2.0 ** -30
        cal = self.cal
        return signal.lfilter([cal.bush_b0_q30 * s, cal.bush_b1_q30 * s],
                              [1.0, -cal.bush_na1_q30 * s], x)

    def _velocity(self, a: np.ndarray) -> np.ndarray:
        """Double high-pass integrated relative acceleration, gear-shifted corner (q8v)."""
        cal = self.cal
        n = a.size
        v_out = np.empty(n)
        vk = cal.vel_shift_start
        m = 0.0
        v = 0.0
        ahp_prev = 0.0
        for i in range(n):
            tick = i + 1
            if vk < cal.vel_shift_final and tick % cal.vel_gear_ticks == 0:
                vk += 1
            e = 2.0 ** -vk
            m += (a[i] - m) * e
            ahp = a[i] - m
            v = v * (1.0 - e) + 0.5 * (ahp + ahp_prev)
            ahp_prev = ahp
            v_out[i] = v
        return v_out

    def _remainder_velocity(self, v_hat_q8v: np.ndarray, corner: int) -> np.ndarray:
        """The velocity R(v) is evaluated at: the estimate, as in the ECU. A study hook
        (benchmarks/velocity_phase.py overrides it); the friction sign keeps the estimate."""
        return v_hat_q8v

    def _remainder(self, v: np.ndarray) -> np.ndarray:
        cal = self.cal
        bp = np.array(cal.rem_v_q8v, float)
        out = np.empty_like(v)
        for sign, vals, slopes in ((1, cal.rem_comp_q8v, cal.rem_slope_comp_q16),
                                   (-1, cal.rem_reb_q8v, cal.rem_slope_reb_q16)):
            sel = v >= 0 if sign > 0 else v < 0
            av = np.abs(v[sel])
            j = np.clip(np.searchsorted(bp, av, side="right") - 1, 0, bp.size - 1)
            r = np.array(vals, float)[j] + (av - bp[j]) * np.array(slopes, float)[j] / 65536.0
            out[sel] = sign * r
        return out

    def _displacement_terms(self, a_rel: np.ndarray
                            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """One corner's exact chain X = LP HP1 HP1 I I a_rel and its three regressors:
        (X[n], spring X[n-1], linear damper (X[n] - X[n-2]) / 2, top mount
        X[n] - 2 X[n-1] + X[n-2])."""
        k = self.cal.bp_shift
        xx = self._lpf(_leaky(_leaky(_hp1(_hp1(a_rel, k), k), k), k))
        xp = np.concatenate([[0.0, 0.0], xx])
        return xx, xp[1:-1], 0.5 * (xp[2:] - xp[:-2]), xp[2:] - 2 * xp[1:-1] + xp[:-2]

    def _heave(self, body: np.ndarray) -> np.ndarray:
        """Per axle the band-passed roll-free body acceleration (a_L + a_R) / 2, (n, 2)."""
        ins = 2.0 ** self.cal.in_shift
        return np.stack([self._band((body[:, 0] + body[:, 1]) * ins * 0.5),
                         self._band((body[:, 2] + body[:, 3]) * ins * 0.5)], 1)

    def _regressors(self, xr: np.ndarray, dr: np.ndarray, fr: np.ndarray, ar: np.ndarray,
                    hinge: np.ndarray) -> np.ndarray:
        """The ten regressors of each axle, (2, n, N_REGRESSORS), before clipping: spring,
        damper, friction and top mount of its two corners, the other axle's strut force at
        nominal damping, and the hinge."""
        cal = self.cal
        sx, sd, sf, sa = (2.0 ** -cal.reg_shift_x, 2.0 ** -cal.reg_shift_d,
                          2.0 ** -cal.reg_shift_f, 2.0 ** -cal.reg_shift_a)
        phi = np.empty((2, xr.shape[0], N_REGRESSORS))
        for ax in range(2):
            cl, cr, ol, orr = AXLES[ax]
            g = cal.cpl_d_gain_q16[ax] / 65536.0
            phi[ax] = np.stack(
                [xr[:, cl] * sx, xr[:, cr] * sx, dr[:, cl] * sd, dr[:, cr] * sd,
                 fr[:, cl] * sf, fr[:, cr] * sf, ar[:, cl] * sa, ar[:, cr] * sa,
                 (xr[:, ol] + xr[:, orr]) * sx * 0.5 + (dr[:, ol] + dr[:, orr]) * sd * 0.5 * g,
                 hinge[:, ax] * sx], 1)
        return phi

    def _noise_moments(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Per accumulated sample, the sensor noise's share of the normal equations,
        ((2, N, N), (2, N)), subtracted from them (errors in variables): None, as in the ECU.
        A study hook (benchmarks/noise_bias.py overrides it)."""
        return None

    def white_noise_moments(self, std_counts: float, n_samples: int = 120_000,
                            settle_samples: int = 12_000, seed: int = 0
                            ) -> tuple[np.ndarray, np.ndarray]:
        """Per accumulated sample, E[phi phi^T] (2, N, N) and E[phi y] (2, N) of white noise
        of `std_counts` per sample in each of the eight sensors, averaged over a record of
        `n_samples` (the first `settle_samples` dropped). Only the linear chains:
        displacement terms, the bush on the linear damper term, the pitch-coupling term and
        the heave output; the remainder, the friction sign and the hinge get none."""
        n = n_samples
        rng = np.random.default_rng(seed)
        body = rng.standard_normal((n, 4)) * std_counts
        wheel = rng.standard_normal((n, 4)) * std_counts
        a_rel = (wheel - body) * 2.0 ** self.cal.in_shift
        terms = [self._displacement_terms(a_rel[:, c]) for c in range(4)]
        xr, vr, ar = (np.stack([t[j] for t in terms], 1) for j in (1, 2, 3))
        dr = np.stack([self._bush(vr[:, c]) for c in range(4)], 1)
        phi = self._regressors(xr, dr, np.zeros_like(xr), ar, np.zeros((n, 2)))
        y = self._heave(body)
        phi, y = phi[:, settle_samples:], y[settle_samples:]
        m = phi.shape[1]
        return (np.einsum("anj,ank->ajk", phi, phi) / m, np.einsum("anj,na->aj", phi, y) / m)

    # -------------------------------------------------------------- the run
    def run(self, body: np.ndarray, wheel: np.ndarray,
            ok: np.ndarray | None = None, ride_height_s12: np.ndarray | None = None,
            ride_fresh: np.ndarray | None = None) -> ReferenceResult:
        cal = self.cal
        body = np.asarray(body, float)
        wheel = np.asarray(wheel, float)
        n = body.shape[0]
        ok = np.ones((n, 4), bool) if ok is None else np.asarray(ok, bool)
        ins = 2.0 ** cal.in_shift
        a = (wheel - body) * ins
        xr = np.zeros((n, 4))
        x0 = np.zeros((n, 4))
        vr = np.zeros((n, 4))
        ar = np.zeros((n, 4))
        dr = np.zeros((n, 4))
        fr = np.zeros((n, 4))
        vhat = np.zeros((n, 4))
        for c in range(4):
            x0[:, c], xr[:, c], vr[:, c], ar[:, c] = self._displacement_terms(a[:, c])
            v = self._velocity(a[:, c])
            vhat[:, c] = v
            rbp = self._band(self._remainder(self._remainder_velocity(v, c)))
            fv = np.clip(v * cal.fric_gain_q16 / 65536.0, -16384.0, 16384.0)
            dr[:, c] = self._bush(vr[:, c] + rbp)
            fr[:, c] = self._bush(self._band(fv))
        yv = self._heave(body)
        lim = float(cal.reg_limit)
        ride = np.zeros((n, 4)) if ride_height_s12 is None else np.asarray(ride_height_s12, float)
        fresh = (np.zeros((n, 4), bool) if ride_fresh is None
                 else np.asarray(ride_fresh, bool))
        rh_mean, rh_n = self._ride_track(vhat, ride, fresh)
        hinge = self._hinge(ride, fresh, rh_mean, rh_n)
        phi = np.clip(self._regressors(xr, dr, fr, ar, hinge), -lim, lim)
        yv = np.clip(yv, -lim, lim)
        # sensor clips and gaps (feedback-free)
        clip = ((np.abs(wheel) >= cal.wheel_clip_raw) | (np.abs(body) >= cal.body_clip_raw))
        # flat top: a valid sample repeating the previous one at |counts| >= flat_clip_min_raw
        for sig in (wheel, body):
            prev = np.vstack([np.zeros((1, 4)), sig[:-1]])
            clip |= ok & (sig == prev) & (np.abs(sig) >= cal.flat_clip_min_raw)
        hard_gate = clip | ~ok
        return self._accumulate(n, phi, yv, x0, vhat, hard_gate, clip, rh_mean, rh_n)

    def _ride_track(self, vhat: np.ndarray, ride: np.ndarray,
                    fresh: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The ride-height mean (raw, less the damper jacking) and its count after each
        tick. Stepped: the EMA runs only while VRELRMS (updated at each axle's solve tick
        from the v^2 mean) is above the excitation limit, and nothing else feeds back."""
        cal = self.cal
        n = vhat.shape[0]
        per = cal.solve_period_ticks
        vms_e = 2.0 ** -cal.vrel_rms_shift
        jack_v = np.array(cal.rh_jack_v_q8v, float)
        jack_f = np.array(cal.rh_jack_force_cn, float)
        jack_k = np.array(cal.rh_raw_per_cn_q16, float) / 65536.0
        vms = np.zeros(4)
        vrms = np.zeros(4)
        mean = np.zeros(4)
        cnt = np.zeros(4, int)
        out_m = np.zeros((n, 4))
        out_n = np.zeros((n, 4), int)
        for i in range(n):
            tick = i + 1
            vms += (vhat[i] ** 2 - vms) * vms_e
            for c in range(4):
                if fresh[i, c] and vrms[c] >= cal.vrel_min_q8v:
                    # minus the damper jacking (the table as floats), then an EMA 2**-shift
                    # with a fast start: weight 2**-s with 2**(s-1) <= n < 2**s
                    jack = float(np.interp(vrms[c], jack_v, jack_f)) * jack_k[c]
                    p = ride[i, c] if cnt[c] == 0 else mean[c]
                    room = cal.rh_contact_raw[c] - p
                    jack *= min(max(room / cal.rh_jack_fade_raw, 0.0), 1.0)
                    r = ride[i, c] - jack
                    s = min(int(cnt[c]).bit_length(), cal.rh_ema_shift)
                    mean[c] = r if cnt[c] == 0 else (mean[c] + (r - mean[c]) * 2.0 ** -s)
                    cnt[c] += 1
            for ax in range(2):
                if tick % per == ax * (per >> 1):
                    for c in AXLES[ax][:2]:
                        vrms[c] = np.sqrt(max(vms[c], 0.0))
            out_m[i] = mean
            out_n[i] = cnt
        return out_m, out_n

    def _hinge(self, ride: np.ndarray, fresh: np.ndarray, rh_mean: np.ndarray,
               rh_n: np.ndarray) -> np.ndarray:
        """The band-passed bumpstop hinge of each axle (q8x): at tick i, the compression
        beyond the contact of the ride values held before it, for corners whose settled
        mean (before it) lies within rh_hinge_near_raw of the contact or beyond it."""
        cal = self.cal
        n = ride.shape[0]
        contact = np.array(cal.rh_contact_raw, float)
        held = np.zeros((n, 4))
        for c in range(4):
            idx = np.flatnonzero(fresh[:, c])
            pos = np.searchsorted(idx, np.arange(n), side="left") - 1  # last before i
            held[:, c] = np.where(pos >= 0, ride[idx[np.maximum(pos, 0)], c], 0.0) \
                if idx.size else 0.0
        m_prev = np.vstack([np.zeros((1, 4)), rh_mean[:-1]])
        n_prev = np.vstack([np.zeros((1, 4), int), rh_n[:-1]])
        on = (n_prev >= cal.rh_min_samples) & (contact - m_prev < cal.rh_hinge_near_raw)
        h = np.where(on, np.maximum(held - contact, 0.0), 0.0) * cal.rh_hinge_q8x_per_raw
        return np.stack([self._band(h[:, 0] + h[:, 1]), self._band(h[:, 2] + h[:, 3])], 1)

    def _rh_settled_at(self, c: int, rh_mean: np.ndarray, rh_n: np.ndarray,
                       limit_raw: float) -> bool:
        """DamperEstimator._rh_settled_at: the settled ride mean of ``c`` is >= limit_raw."""
        return bool(rh_n[c] >= self.cal.rh_min_samples and rh_mean[c] >= limit_raw)

    def _ride_load_kg(self, c: int, rh_mean: np.ndarray, rh_n: np.ndarray) -> float:
        """The ride-height load through the nominal static curve, 0.0 when not usable
        (DamperEstimator.ride_static_load_kg)."""
        cal = self.cal
        p = c ^ 1
        if (min(rh_n[c], rh_n[p]) < cal.rh_min_samples or rh_mean[c] >= cal.rh_max_raw[c]
                or abs(rh_mean[c] - rh_mean[p]) > cal.rh_lr_max_raw):
            return 0.0
        x = float(rh_mean[c])
        m = cal.ms_design_kg[c] + x * cal.rh_kg_per_raw_q16[c] / 65536.0
        m += max(x - cal.rh_contact_raw[c], 0.0) * cal.rh_stop_kg_per_raw_q16[c] / 65536.0
        if m < cal.ms_min_kg[c]:
            return 0.0
        return m

    def _ride_load_trusted(self, c: int, m: float, ms_est: float) -> float:
        """DamperEstimator._ride_load_trusted: m, or 0.0 when lighter than a clean load
        estimate allows."""
        cal = self.cal
        if ms_est >= cal.ms_min_kg[c] and m < ms_est * cal.rh_vs_est_min_q15 / 32768.0:
            return 0.0
        return m

    def _accumulate(self, n: int, phi: np.ndarray, yv: np.ndarray, x0: np.ndarray,
                    vhat: np.ndarray, hard_gate: np.ndarray, clip: np.ndarray,
                    rh_mean_t: np.ndarray, rh_n_t: np.ndarray) -> ReferenceResult:
        cal = self.cal
        per = cal.solve_period_ticks
        lam = 1.0 - 2.0 ** -cal.forget_shift
        ms_design = np.array(cal.ms_design_kg, float)
        tpk = np.array(cal.travel_per_kg_q8x, float)
        thr = np.array(cal.stop_gate_travel_q8x, float) - cal.stop_margin_q8x
        hgain = np.array(cal.health_gain_q16, float) / 65536.0
        mgain = np.array(cal.ms_gain_q16, float) / 65536.0
        vms_e = 2.0 ** -cal.vrel_rms_shift
        rr = np.zeros((2, N_REGRESSORS, N_REGRESSORS))
        ry = np.zeros((2, N_REGRESSORS))
        noise = self._noise_moments()
        holdoff = [cal.warmup_ticks, cal.warmup_ticks]
        valid = [0, 0]
        n_acc = [0, 0]
        acc_mask: list[list[int]] = [[], []]
        h_ema = np.full(4, np.nan)
        hw_ema = np.full(4, np.nan)
        spread = np.ones(4)
        n_est = np.zeros(4, int)
        ms_est = np.zeros(4)
        ms_gate = np.zeros(4)
        conf = np.zeros(4)
        vms = np.zeros(4)
        vrms = np.zeros(4)
        stop_ticks = np.zeros(4)
        stop_frac = np.zeros(4)
        rough_hold = np.zeros(4, int)
        verdict = [LEARNING] * 4
        out_t, out_h, out_m, out_c, out_s = [], [], [], [], []
        for i in range(n):
            tick = i + 1
            vms += (vhat[i] ** 2 - vms) * vms_e
            rh_mean = rh_mean_t[i]
            rh_n = rh_n_t[i]
            for c in range(4):
                if clip[i, c]:
                    rough_hold[c] = cal.rough_ticks_hold
                elif rough_hold[c]:
                    rough_hold[c] -= 1
            stat = np.where(n_est >= cal.load_gate_min_est,
                            np.maximum(ms_gate - ms_design, 0.0) * tpk, 0.0)
            stop = x0[i] + stat > thr
            stop_ticks += stop
            for ax in range(2):
                cl, cr = AXLES[ax][0], AXLES[ax][1]
                if hard_gate[i, cl] or hard_gate[i, cr]:
                    holdoff[ax] = max(holdoff[ax], cal.holdoff_ticks)
                elif stop[cl] or stop[cr]:
                    holdoff[ax] = max(holdoff[ax], cal.stop_holdoff_ticks)
                if holdoff[ax] > 0:
                    holdoff[ax] -= 1
                else:
                    acc_mask[ax].append(i)
                    n_acc[ax] += 1
                    valid[ax] += 1
                if tick % per == ax * (per >> 1):
                    idx = np.array(acc_mask[ax], int)
                    acc_mask[ax] = []
                    if idx.size:
                        p = phi[ax, idx]
                        rr[ax] += p.T @ p
                        ry[ax] += p.T @ yv[idx, ax]
                        if noise is not None:
                            rr[ax] -= idx.size * noise[0][ax]
                            ry[ax] -= idx.size * noise[1][ax]
                    rr[ax] *= lam
                    ry[ax] *= lam
                    for c in (cl, cr):
                        stop_frac[c] += (stop_ticks[c] / per - stop_frac[c]) / 8.0
                        stop_ticks[c] = 0
                        vrms[c] = np.sqrt(max(vms[c], 0.0))
                    n_new = n_acc[ax]
                    n_acc[ax] = 0
                    if n_new == 0:
                        for c in (cl, cr):
                            if ms_gate[c] > ms_design[c]:
                                ms_gate[c] -= (ms_gate[c] - ms_design[c]) / 8.0
                        continue
                    if valid[ax] < per:
                        continue
                    th = np.linalg.lstsq(rr[ax], ry[ax], rcond=None)[0]
                    for side, c in ((0, cl), (1, cr)):
                        if th[side] <= 0:
                            continue
                        hq = float(np.clip(th[2 + side] / th[side] * hgain[c], 0.0, 2.0))
                        ms_est[c] = mgain[c] / th[side]
                        hw = hq
                        ref = float(cal.ms_worn_ref_kg[c] if ms_est[c] >= cal.ms_min_kg[c]
                                    else cal.ms_worn_ref_stiff_kg[c])
                        floor = float(cal.ms_floor_kg[c])
                        m_static = self._ride_load_kg(c, rh_mean, rh_n)
                        m_rh = self._ride_load_trusted(c, m_static, float(ms_est[c]))
                        if m_rh:
                            floor = m_rh * cal.rh_floor_q15 / 32768.0
                            ref = m_rh * cal.rh_ref_q15 / 32768.0
                        elif self._rh_settled_at(c, rh_mean, rh_n, cal.rh_contact_raw[c]):
                            ref = max(ref, float(cal.ms_worn_ref_stiff_kg[c]))
                        share = (cal.rh_ref_share_q15 / 32768.0
                                 if m_rh and stop_frac[c] <= cal.rough_stop_frac_q15 / 32768.0
                                 else 1.0)
                        if 0.0 < ms_est[c] < ref:
                            hw = min(hq * (1.0 + share * (ref / ms_est[c] - 1.0)),
                                     65535 / 32768.0)
                        if 0.0 < ms_est[c] < floor:
                            hq = min(hq * floor / ms_est[c], 65535 / 32768.0)
                        if 0.0 < m_static < ms_est[c]:
                            hq = hq * m_static / ms_est[c]
                        ms_gate[c] = ms_est[c] if n_est[c] == 0 else (
                            ms_gate[c] + (ms_est[c] - ms_gate[c]) / 8.0)
                        if n_est[c] == 0:
                            h_ema[c] = hq
                            hw_ema[c] = hw
                        else:
                            ke = 2.0 ** -cal.h_ema_shift
                            hw_ema[c] += (hw - hw_ema[c]) * ke
                            h_ema[c] += (hq - h_ema[c]) * ke
                            spread[c] += (abs(hq - h_ema[c]) - spread[c]) / 8.0
                        n_est[c] += 1
                        data = min(valid[ax], cal.conf_ticks_full) / cal.conf_ticks_full
                        sp = spread[c] / (cal.conf_spread_ref_q15 / 32768.0)
                        conf[c] = data * max(0.0, 1.0 - sp)
            if tick % per == 0:
                st = self._states(tick, rough_hold, stop_frac, n_est, ms_est, vrms, conf,
                                  h_ema, hw_ema, verdict, rh_mean, rh_n)
                out_t.append(tick)
                out_h.append(h_ema.copy())
                out_m.append(np.where(n_est > 0, ms_est, np.nan))
                out_c.append(conf.copy())
                out_s.append(st)
        return ReferenceResult(np.array(out_t), np.array(out_h).reshape(-1, 4),
                               np.array(out_m).reshape(-1, 4), np.array(out_c).reshape(-1, 4),
                               np.array(out_s, int).reshape(-1, 4))

    def _states(self, tick: int, rough_hold: np.ndarray, stop_frac: np.ndarray,
                n_est: np.ndarray, ms_est: np.ndarray, vrms: np.ndarray, conf: np.ndarray,
                h_ema: np.ndarray, hw_ema: np.ndarray, verdict: list[int],
                rh_mean: np.ndarray, rh_n: np.ndarray) -> list[int]:
        cal = self.cal
        out = []
        worn, okv = cal.worn_q15 / 32768.0, cal.ok_q15 / 32768.0
        worn_rough = cal.worn_rough_q15 / 32768.0
        for c in range(4):
            rough = bool(rough_hold[c]) or stop_frac[c] > cal.rough_stop_frac_q15 / 32768.0
            load_out = n_est[c] and not cal.ms_stiff_min_kg[c] <= ms_est[c] <= cal.ms_max_kg[c]
            if tick < cal.warmup_ticks:
                s = INIT
            elif rough:  # WORN against worn_rough below rough_worn_stop_frac, else none
                judged = (not rough_hold[c] and not load_out
                          and stop_frac[c] <= cal.rough_worn_stop_frac_q15 / 32768.0
                          and vrms[c] >= cal.vrel_min_q8v
                          and conf[c] * 200.0 >= cal.conf_min_halfpct)
                s = WORN if judged and h_ema[c] < worn_rough and hw_ema[c] < worn_rough else (
                    ROAD_TOO_ROUGH)
            elif load_out:
                s = NO_VERDICT_LOAD
            elif vrms[c] < cal.vrel_min_q8v:
                s = NOT_ENOUGH_EXCITATION
            elif conf[c] * 200.0 < cal.conf_min_halfpct:
                s = LEARNING
            else:
                h = h_ema[c]
                v = verdict[c]
                if h < worn and hw_ema[c] < worn:
                    v = WORN
                elif h > okv:
                    v = OK
                elif v not in (OK, WORN):
                    v = OK
                elif v == WORN and hw_ema[c] > okv:
                    v = OK
                verdict[c] = v
                s = v
                if v != WORN and (ms_est[c] < cal.ms_min_kg[c]
                                  or self._rh_settled_at(c, rh_mean, rh_n, cal.rh_max_raw[c])):
                    s = NO_VERDICT_LOAD
            out.append(s)
        return out
