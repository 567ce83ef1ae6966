"""The ECU's calibration: integer tables only (generated offline by `shockbench calibrate`).

Units used in the field names (see docs/estimator.md for the derivations):
- ``_q8c``: accelerometer counts (Q4.11 g) scaled by 2**8; ``_q8v`` velocity in counts x
  samples x 2**8 (the unit of the integrated relative acceleration); ``_q8x`` displacement in
  counts x samples**2 x 2**8.
- ``_shift``: a power-of-two exponent; ``_ticks``: 200 Hz samples; ``_q15`` fraction of one.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

N_CORNERS = 4
N_REGRESSORS = 10  # per axle: X_L X_R D_L D_R F_L F_R A_L A_R, other axle, bumpstop
REM_POINTS = 8  # breakpoints of the damper remainder table per direction (incl. 0)
# Scaled normal equations (int32 words): entry (i, j) holds sum(phi_i phi_j) * 2**-(s_i + s_j)
# with a per-regressor shift s_i >= NE_SHIFT_MIN, renormalised once per solve so that every
# diagonal word stays below 2**NE_DIAG_BITS (docs/estimator.md, "Normal equations in 32 bits").
NE_SHIFT_MIN = 10
NE_DIAG_BITS = 26


@dataclass(frozen=True)
class Calibration:
    """Every constant of the ECU core, as ints. Raises ``ValueError`` on an impossible table."""

    sample_rate_hz: int
    # Band-pass: leaky pole p = 1 - 2**-bp_shift in every HP1 / integrator stage.
    bp_shift: int
    in_shift: int  # a_rel and body counts are scaled by 2**in_shift before filtering
    lp_stage_q31: tuple[int, int, int, int, int]  # b0 b1 b2 -a1 -a2, CMSIS order
    lp_post_shift: int
    # Velocity estimate for the nonlinear remainder: double high-pass, gear-shifted corner.
    vel_shift_start: int
    vel_shift_final: int
    vel_gear_ticks: int  # ticks between raising the velocity shift by one
    # Regressor scaling (right shifts applied before the normal-equation products).
    reg_shift_x: int
    reg_shift_d: int
    reg_shift_f: int
    reg_shift_a: int
    reg_limit: int  # regressors saturate at +-reg_limit (counted)
    # Damper remainder R(v) = (F_nom(v) - c0*v)/c0 in _q8v units, piecewise linear in v.
    rem_v_q8v: tuple[int, ...]  # breakpoints >= 0, first 0, increasing
    rem_comp_q8v: tuple[int, ...]  # remainder at +v (compression)
    rem_reb_q8v: tuple[int, ...]  # remainder at -v (rebound), value at -v
    rem_slope_comp_q16: tuple[int, ...]  # segment slopes, Q16 (last one extrapolates)
    rem_slope_reb_q16: tuple[int, ...]
    fric_gain_q16: int  # friction regressor sat(v * gain >> 16) in Q14, +-2**14
    # Least squares: block forgetting every solve period, solve once per period.
    solve_period_ticks: int
    forget_shift: int  # R <- R - R >> forget_shift once per period
    ridge_q30: int  # added to the normalised diagonal (Q30) before the solve
    warmup_ticks: int  # no accumulation before this many valid ticks
    holdoff_ticks: int  # no accumulation this long after a clip or a missing sample
    stop_holdoff_ticks: int  # ... and this long after a near-contact with the bumpstop
    load_gate_min_est: int  # solves before the load estimate shifts the stop gate
    # Health: h = (theta_D / theta_X) * health_gain; Q16 gain per corner.
    health_gain_q16: tuple[int, int, int, int]
    # Load: ms_est = ms_gain / theta_X (kg); static travel change per kg.
    ms_design_kg: tuple[int, int, int, int]
    ms_gain_q16: tuple[int, int, int, int]  # ms_est_kg = (ms_gain_q16 / ratio_x) see docs
    travel_per_kg_q8x: tuple[int, int, int, int]  # static compression per extra kg
    stop_gate_travel_q8x: tuple[int, int, int, int]  # compression (from design) not to pass
    stop_margin_q8x: int
    ms_floor_kg: tuple[int, int, int, int]  # lightest plausible load: below, h is rescaled
    ms_worn_ref_kg: tuple[int, int, int, int]  # WORN must hold with h rescaled to this load
    ms_min_kg: tuple[int, int, int, int]  # below: spring term stiffer than the spring (stop)
    # ms_stiff_min_kg <= load estimate < ms_min_kg: a stiffened corner, judged only for WORN,
    # with h rescaled to ms_worn_ref_stiff_kg (which covers the heaviest corner); below: none
    ms_stiff_min_kg: tuple[int, int, int, int]
    ms_worn_ref_stiff_kg: tuple[int, int, int, int]
    ms_max_kg: tuple[int, int, int, int]  # above: static position too close to the stop
    # Gating and verdicts.
    wheel_clip_raw: int  # |wheel counts| >= this: road too rough (sensor full scale)
    body_clip_raw: int
    # |counts| >= this and equal to the previous sample: a sensor clipped at its own full
    # scale (any range: 8 g reads +-16383), treated as a clip
    flat_clip_min_raw: int
    vrel_min_q8v: int  # relative-velocity rms below this: not enough excitation
    vrel_rms_shift: int  # EMA shift of the v^2 mean
    vrel_out_gain_q16: int  # VREL_RMS raw (1/64 mm/s) = rms_q8v * gain >> 16
    worn_q15: int
    ok_q15: int  # hysteresis: back to OK above this
    h_ema_shift: int  # EMA of the 1 s health estimates (reported, WORN decision): 2**-shift
    conf_min_halfpct: int  # confident when at or above
    conf_spread_ref_q15: int  # spread of h giving zero confidence
    conf_ticks_full: int  # valid ticks for full data confidence
    rough_ticks_hold: int  # ROAD_TOO_ROUGH shown this long after a clip
    rough_stop_frac_q15: int  # ROAD_TOO_ROUGH above this near-stop fraction of the time
    # rough_stop_frac_q15 < near-stop fraction <= rough_worn_stop_frac_q15: judged only for
    # WORN, against the stricter worn_rough_q15 (never OK); equal fractions close the band
    rough_worn_stop_frac_q15: int
    worn_rough_q15: int
    # Ride height (optional RIDE_HEIGHT input, raw 0.05 mm, + = compression from the design
    # ride height). Its mean while the suspension moves (friction broken) gives the corner
    # load through the nominal static curve: spring up to rh_contact_raw, spring + soft
    # bumpstop stage beyond; not used at or beyond rh_max_raw (hard stage) or before
    # rh_min_samples values. That load, times rh_floor_q15 / rh_ref_q15, replaces the
    # fixed load floor and both WORN references (ms_floor_kg, ms_worn_ref_kg,
    # ms_worn_ref_stiff_kg).
    rh_ema_shift: int  # EMA of the ride height: 2**-shift per value (after a fast start)
    rh_min_samples: int
    rh_kg_per_raw_q16: tuple[int, int, int, int]  # spring: kg of load per raw count
    rh_stop_kg_per_raw_q16: tuple[int, int, int, int]  # soft bumpstop stage, added
    rh_contact_raw: tuple[int, int, int, int]
    rh_max_raw: tuple[int, int, int, int]
    rh_floor_q15: int
    rh_ref_q15: int
    # Share of that reference's rescaling the WORN health gets when the load estimate reads
    # light, where the corner's near-stop fraction is at most rough_stop_frac_q15 (32768:
    # all of it): what stiffens the spring term (friction, stop contacts) also adds to the
    # damper term, so h reads less light than the load estimate
    rh_ref_share_q15: int
    # plausibility: where the spring term is clean (load estimate >= ms_min_kg, which
    # stiffening can only lower), a ride-height load below ms_est * rh_vs_est_min_q15 is
    # not used (a sensor reading light would lower the WORN reference); nor is one below
    # ms_min_kg
    rh_vs_est_min_q15: int
    # ... nor one whose axle partner's ride height differs by more than this (raw; a single
    # faulty sensor), nor one without a settled partner
    rh_lr_max_raw: int
    # Damper jacking: a ride value is first reduced by the nominal damper's mean force
    # (cN, rebound-heavy: pulls the corner down) at the current relative-velocity rms,
    # piecewise linear over rh_jack_v_q8v (Q24 slopes; the table ends flat), through
    # rh_raw_per_cn_q16 (1 / spring rate, raw counts per cN, Q16), faded linearly to 0
    # over the last rh_jack_fade_raw of mean travel before rh_contact_raw (stop contacts
    # push back there)
    rh_jack_v_q8v: tuple[int, ...]
    rh_jack_force_cn: tuple[int, ...]
    rh_jack_slope_q24: tuple[int, ...]
    rh_raw_per_cn_q16: tuple[int, int, int, int]
    rh_jack_fade_raw: int
    # Bumpstop hinge (the axle's 10th regressor): the held ride value's compression beyond
    # rh_contact_raw, summed over the axle's corners whose settled ride mean lies within
    # rh_hinge_near_raw of their contact or beyond it, times rh_hinge_q8x_per_raw, through
    # the band-pass. A corner whose mean rests at or beyond the contact is judged WORN at
    # ms_worn_ref_stiff_kg (the soft stop's rate, and so its load, is not known)
    rh_hinge_near_raw: int
    rh_hinge_q8x_per_raw: int
    # Pitch coupling (the 9th): the other axle's mean spring term plus its mean damper term
    # times cpl_d_gain_q16 (per axle: the other axle's 1 / health gain, Q16), i.e. the other
    # axle's strut force at nominal damping
    cpl_d_gain_q16: tuple[int, int]
    # Top-mount bush: y = b0 x + b1 x[n-1] + na1 y[n-1] (Q30) on the damper and friction
    # regressors; identity (1 << 30, 0, 0) for a rigid mount.
    bush_b0_q30: int
    bush_b1_q30: int
    bush_na1_q30: int

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            vals = v if isinstance(v, tuple) else (v,)
            for x in vals:
                if not isinstance(x, int) or isinstance(x, bool):
                    raise ValueError(f"calibration {f.name}: {x!r} is not an int")
        if self.sample_rate_hz != 200:
            raise ValueError(f"calibration sample_rate_hz must be 200, got {self.sample_rate_hz}")
        for name in ("bp_shift", "vel_shift_start", "vel_shift_final", "forget_shift",
                     "h_ema_shift"):
            s = getattr(self, name)
            if not 1 <= s <= 20:
                raise ValueError(f"calibration {name} must be 1..20, got {s}")
        if self.vel_shift_start > self.vel_shift_final:
            raise ValueError("calibration vel_shift_start must not exceed vel_shift_final")
        n = self._breakpoints("rem_v_q8v")
        for name in ("rem_comp_q8v", "rem_reb_q8v", "rem_slope_comp_q16", "rem_slope_reb_q16"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"calibration {name} needs {n} entries")
        for name in ("health_gain_q16", "ms_design_kg", "ms_gain_q16", "travel_per_kg_q8x",
                     "stop_gate_travel_q8x", "ms_floor_kg", "ms_worn_ref_kg", "ms_min_kg",
                     "ms_max_kg", "ms_stiff_min_kg", "ms_worn_ref_stiff_kg",
                     "rh_kg_per_raw_q16", "rh_stop_kg_per_raw_q16", "rh_contact_raw",
                     "rh_max_raw", "rh_raw_per_cn_q16"):
            if len(getattr(self, name)) != N_CORNERS:
                raise ValueError(f"calibration {name} needs 4 entries (FL FR RL RR)")
        if not 0 < self.ok_q15 < 65536 or not 0 < self.worn_q15 <= self.ok_q15:
            raise ValueError("calibration needs 0 < worn_q15 <= ok_q15")
        if not 0 < self.worn_rough_q15 <= self.worn_q15:
            raise ValueError("calibration needs 0 < worn_rough_q15 <= worn_q15")
        if not 0 <= self.rough_stop_frac_q15 <= self.rough_worn_stop_frac_q15 <= 32768:
            raise ValueError("calibration needs 0 <= rough_stop_frac_q15 <= "
                             "rough_worn_stop_frac_q15 <= 32768")
        if not 1 <= self.rh_ema_shift <= 12 or self.rh_min_samples < 1:
            raise ValueError("calibration needs 1 <= rh_ema_shift <= 12, rh_min_samples >= 1")
        if not all(0 < getattr(self, n) <= 65535 for n in ("rh_floor_q15", "rh_ref_q15",
                                                           "rh_vs_est_min_q15")):
            raise ValueError("calibration rh_floor_q15, rh_ref_q15 and rh_vs_est_min_q15 "
                             "must be 1..65535")
        if not 0 < self.rh_ref_share_q15 <= 32768:
            raise ValueError("calibration rh_ref_share_q15 must be 1..32768")
        for c in range(N_CORNERS):
            if not (-2048 < self.rh_contact_raw[c] <= 2047 and -2048 < self.rh_max_raw[c] <= 2047
                    and 0 < self.rh_kg_per_raw_q16[c] < 1 << 24
                    and 0 <= self.rh_stop_kg_per_raw_q16[c] < 1 << 24):
                raise ValueError("calibration ride height: need rh_contact_raw and "
                                 "rh_max_raw in -2047..2047 and 0 < rh_kg_per_raw_q16 < "
                                 "2**24 at every corner")
        nj = self._breakpoints("rh_jack_v_q8v")
        if len(self.rh_jack_force_cn) != nj or len(self.rh_jack_slope_q24) != nj:
            raise ValueError(f"calibration rh_jack_force_cn and rh_jack_slope_q24 need {nj} "
                             "entries")
        jv, jf, js = self.rh_jack_v_q8v, self.rh_jack_force_cn, self.rh_jack_slope_q24
        if any(abs(jf[i] + ((jv[i + 1] - jv[i]) * js[i] >> 24) - jf[i + 1]) > 2
               for i in range(nj - 1)):
            raise ValueError("calibration damper jacking: rh_jack_slope_q24 does not join "
                             "the rh_jack_force_cn breakpoints (within 2 cN)")
        fmax = max(self.rh_jack_force_cn)
        if not (self.rh_jack_v_q8v[-1] < 1 << 31 and self.rh_jack_slope_q24[-1] == 0
                and all(0 <= f < 1 << 20 for f in self.rh_jack_force_cn)
                and all(abs(s) < 1 << 24 for s in self.rh_jack_slope_q24)
                and all(0 < r < 1 << 16 for r in self.rh_raw_per_cn_q16)
                and fmax * max(self.rh_raw_per_cn_q16) < 1024 << 16
                and 0 < self.rh_jack_fade_raw < 4096):
            raise ValueError("calibration damper jacking: need breakpoints below 2**31, a "
                             "flat end (last slope 0), forces 0..2**20 cN, |slopes| < 2**24, "
                             "0 < rh_raw_per_cn_q16 < 2**16, a correction below 1024 raw "
                             "counts and 0 < rh_jack_fade_raw < 4096")
        if not (0 <= self.rh_hinge_near_raw < 4096 and 0 <= self.rh_hinge_q8x_per_raw
                and 2 * (2047 - min(self.rh_contact_raw)) * self.rh_hinge_q8x_per_raw
                < 1 << 31):
            raise ValueError("calibration bumpstop hinge: need 0 <= rh_hinge_near_raw < 4096 "
                             "and an axle's hinge input (2 x (2047 - rh_contact_raw) x "
                             "rh_hinge_q8x_per_raw) below 2**31")
        if len(self.cpl_d_gain_q16) != 2 or any(not 0 <= g < 1 << 24
                                                for g in self.cpl_d_gain_q16):
            raise ValueError("calibration cpl_d_gain_q16 needs 2 entries (front, rear axle) "
                             "in 0..2**24")
        if not 0 < self.rh_lr_max_raw < 4096:
            raise ValueError("calibration rh_lr_max_raw must be 1..4095 raw counts")
        if self.solve_period_ticks < 2 or self.solve_period_ticks % 2:
            raise ValueError("calibration solve_period_ticks must be even and >= 2")
        if not 0 < self.vel_gear_ticks < 1 << 16:
            raise ValueError("calibration vel_gear_ticks must be 1..65535 ticks")
        if (self.solve_period_ticks * self.reg_limit * self.reg_limit
                >> (2 * NE_SHIFT_MIN)) >= 1 << 30:
            raise ValueError("calibration: solve_period_ticks x reg_limit**2 x "
                             f"2**-{2 * NE_SHIFT_MIN} must stay below 2**30, or one period of "
                             "full-scale regressors can overflow the int32 normal equations")
        for name in ("ms_floor_kg", "ms_worn_ref_kg", "ms_min_kg", "ms_max_kg",
                     "ms_stiff_min_kg", "ms_worn_ref_stiff_kg"):
            if any(not 1 <= m <= 0x7FFF for m in getattr(self, name)):
                raise ValueError(f"calibration {name} must be 1..32767 kg")
        if not 0 < self.flat_clip_min_raw <= 32767:
            raise ValueError("calibration flat_clip_min_raw must be 1..32767 counts")
        if not (0 < self.bush_b0_q30 <= 1 << 30 and abs(self.bush_b1_q30) <= 1 << 30
                and 0 <= self.bush_na1_q30 < 1 << 30):
            raise ValueError("calibration bush_*_q30: need 0 < b0 <= 1, |b1| <= 1, "
                             "0 <= -a1 < 1 (a stable first-order section)")
        if any(lo >= hi for lo, hi in zip(self.ms_min_kg, self.ms_max_kg, strict=True)):
            raise ValueError("calibration needs ms_min_kg < ms_max_kg at every corner")
        if any(s > m for s, m in zip(self.ms_stiff_min_kg, self.ms_min_kg, strict=True)):
            raise ValueError("calibration needs ms_stiff_min_kg <= ms_min_kg at every corner")
        if any(r < w for r, w in zip(self.ms_worn_ref_stiff_kg, self.ms_worn_ref_kg,
                                     strict=True)):
            raise ValueError("calibration needs ms_worn_ref_stiff_kg >= ms_worn_ref_kg at "
                             "every corner")

    def _breakpoints(self, name: str) -> int:
        """The number of breakpoints of table ``name``; raises unless >= 2, from 0, rising."""
        v = getattr(self, name)
        if len(v) < 2 or v[0] != 0 or any(b <= a for a, b in zip(v, v[1:], strict=False)):
            raise ValueError(f"calibration {name} must start at 0 and increase")
        return len(v)
