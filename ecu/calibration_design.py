"""Offline design of the integer calibration from documented vehicle data (floats, numpy).

Used by `shockbench calibrate` and by the float reference; never imported by ecu/core.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

from dbc import ACCEL_LSB_MPS2, STANDARD_GRAVITY_MPS2
from ecu.core.calibration import Calibration

FS_HZ = 200
T_S = 1.0 / FS_HZ
IN_SHIFT = 8
#: m/s of relative velocity per q8v unit (counts x samples x 2**8).
MPS_PER_Q8V = ACCEL_LSB_MPS2 * T_S / (1 << IN_SHIFT)
#: m of relative displacement per q8x unit.
M_PER_Q8X = ACCEL_LSB_MPS2 * T_S * T_S / (1 << IN_SHIFT)
GRAVITY_MPS2 = STANDARD_GRAVITY_MPS2


@dataclass(frozen=True)
class VehicleData:
    """The documented vehicle calibration data (thesis Tables 3.1, 3.2; design values)."""

    velocity_mps: tuple[float, ...] = (0.05, 0.1, 0.3, 0.6, 1.0, 1.2, 1.5)
    rebound_n: tuple[float, ...] = (421, 735, 1303, 1649, 2127, 2362, 2744)
    compression_n: tuple[float, ...] = (284, 343, 461, 627, 862, 1000, 1196)
    ks_n_per_m: tuple[float, float, float, float] = (28_000.0, 28_000.0, 26_000.0, 26_000.0)
    ms_design_kg: tuple[float, float, float, float] = (566.0, 566.0, 480.0, 480.0)
    # The model is trusted up to this compression (from the design position): the soft
    # stage of the bumpstop (27-70 mm, 60 N/mm) is absorbed by the spring term well
    # enough; gating at first contact (27 mm) lost whole axles of heavy or rough-road
    # runs (ROAD_TOO_ROUGH, NO_VERDICT_LOAD) for no accuracy gain (docs/estimator.md).
    stop_gate_travel_m: float = 0.040
    stop_margin_m: float = 0.003
    # lightest plausible corner load (front 500 kg; rear scaled alike): a load estimate
    # below it means a stiffened spring term (bumpstop, friction stick)
    ms_floor_kg: tuple[float, float, float, float] = (500.0, 500.0, 424.0, 424.0)
    # the WORN decision rescales h to at least this load (a light corner must look worn
    # even if it carried this much; trades coverage on light fronts for no false alarm).
    # A stiffened corner reads h * ms_est / ms_true, so the rescaled h is h * ref / ms_true:
    # h = 0.9 stays above the 0.80 threshold up to ms_true = 1.125 ref. 580 / 507 kg (was
    # 560 / 490): on the second, independent simulator (benchmarks/second_simulator.py
    # --stress, every damper at 0.9, fronts 600-660 kg) 560 / 490 gave 9 and 3 false
    # "service damper" corners of 256 on two seed sets (620-640 kg fronts, 526-543 kg rears,
    # resting within 5 mm of the bumpstop), 580 / 507 none. The price is detection of light
    # corners: 65 -> 58 of 127 in the full suite (docs/estimator.md).
    ms_worn_ref_kg: tuple[float, float, float, float] = (580.0, 580.0, 507.0, 507.0)
    # plausible sprung mass per corner (front 430-655 kg; rears scaled by the design
    # masses, 480/566): below, the spring term is stiffer than the spring (on the stop);
    # above, the static position is within the stop margin
    ms_min_kg: tuple[float, float, float, float] = (430.0, 430.0, 365.0, 365.0)
    ms_max_kg: tuple[float, float, float, float] = (655.0, 655.0, 555.0, 555.0)
    # A load estimate in ms_stiff_min_kg..ms_min_kg is a corner stiffened by its stop (a
    # 700 kg front on its stop reads ~350 kg): judged only for WORN, never OK, with h
    # rescaled to ms_worn_ref_stiff_kg. h = 0.9 then stays above 0.80 up to 1.125 x 680 =
    # 765 kg under the equal-factor model; the second simulator's 660-700 kg fronts on
    # their stops read h / ms about 2 % below it, and 622 kg gave 6 false of 256 there,
    # 680 none. Full suite 61 -> 73 of 127 detected, 0 false (docs/estimator.md).
    # The band reaches down to 150 kg (was 340): the plant's 630-700 kg fronts deep on
    # their stops read 170-340 kg, and their healthy corners there read 0.97 or more
    # rescaled (the second simulator's, 280-340 kg, 0.85 or more). Cached full suite
    # 79 -> 85 of 127, 0 false; every second-simulator grid still 0 false.
    ms_stiff_min_kg: tuple[float, float, float, float] = (150.0, 150.0, 127.0, 127.0)
    ms_worn_ref_stiff_kg: tuple[float, float, float, float] = (680.0, 680.0, 594.0, 594.0)
    # Nominal bumpstop (thesis 3.3: spring alone up to 27 mm of compression from the design
    # ride height, then a linear soft stage to 70 mm; its rate is part data, 60 N/mm).
    bumpstop_free_travel_m: float = 0.027
    bumpstop_soft_end_m: float = 0.070
    bumpstop_soft_n_per_m: float = 60_000.0
    # Ride-height input (RIDE_HEIGHT, 0.05 mm): the load it gives replaces the fixed floor
    # and WORN references, scaled by these factors; used from 30 s of values while the
    # suspension moves (50 Hz). Only where the spring alone carries the corner (static
    # travel below rh_max, 3 mm before the stop): the soft stage's rate is the least known
    # part of the static curve. With the stop curve (rh_max 65 mm) and a 0.96 reference the
    # second simulator's heavy and stress grids gave 1-2 false service dampers of 256;
    # with 24 mm, reference 1.0 and floor 0.92, none (docs/estimator.md, Ride height).
    ride_height_lsb_m: float = 0.00005
    rh_ema_shift: int = 10  # ~20 s at 50 Hz
    rh_min_samples: int = 1500
    rh_floor: float = 0.92
    rh_ref: float = 1.0
    # WORN health of a corner whose load estimate reads light (and that rarely nears its
    # stop): h_raw * (1 + share * (ref / ms_est - 1)). Over the full suite's valid solves
    # h_raw / h ~ (ms_est / m)^0.79 (docs/estimator.md, "The WORN health: part of the
    # ride-load factor"); 0.8 with the second simulator's stress grids at 0 false
    rh_ref_share: float = 0.8
    rh_max_m: float = 0.024
    rh_vs_est_min: float = 0.9375
    rh_lr_max_m: float = 0.015  # left-right ride-height difference still plausible
    # Damper jacking (docs/estimator.md, Ride height): rebound is stronger than
    # compression, so while driving the mean damper force pulls the corner down by
    # -E[F_nom(v)] / Ks, v ~ N(0, sigma), sigma the relative-velocity rms the ECU measures:
    # 1-7 mm up to 0.15 m/s, up to 3.5 % of the load. Tabulated at these sigmas up to
    # rh_jack_sigma_full_mps; from there linearly to 0 at rh_jack_sigma_zero_mps and 0
    # beyond (rough roads: stop contacts and top-out push back; on the plant the mean shift
    # of corners far from the stop follows the expectation within 0.5 mm up to 0.15 m/s
    # and falls below it beyond). Faded out by mean travel over the last rh_jack_fade_m
    # before the stop contact (the stop pushes back: near it the expectation over-predicts
    # by 1-4 mm).
    rh_jack_sigma_mps: tuple[float, ...] = (0.0, 0.01, 0.02, 0.035, 0.05, 0.075, 0.10, 0.125)
    rh_jack_sigma_full_mps: float = 0.15
    rh_jack_sigma_zero_mps: float = 0.40
    rh_jack_fade_m: float = 0.017
    # The bumpstop hinge regressor is on for a corner whose mean ride height lies within
    # this of the stop's first contact (docs/estimator.md "Bumpstop hinge").
    rh_hinge_near_m: float = 0.010
    friction_v0_mps: float = 0.005
    lp_hz: float = 8.0  # low enough that the top-mount series compliance stays small
    bp_shift: int = 7  # HP1 corner ~ 0.25 Hz
    vrel_min_mps: float = 0.004
    vel_shift_final: int = 9  # velocity estimate's high-pass: 0.06 Hz (less drift)
    stop_holdoff_ticks: int = 30  # 150 ms: the 20 Hz low-pass tail of a stop contact
    load_gate_min_est: int = 20
    rough_stop_frac: float = 0.05  # near-stop time fraction giving ROAD_TOO_ROUGH
    # Above it and up to rough_worn_stop_frac, a corner is judged only for WORN, against
    # worn_rough (never OK): frequent stop contacts bias h low, so only a clearly worn
    # damper is called worn there. Equal fractions: no such band.
    # 0.20 / 0.75: cached full suite 73 -> 79 of 127 detected, second simulator regular
    # 60 -> 66 of 96, 0 false everywhere; its h = 0.9 corners read down to 0.79 in the
    # band, and 0.80 there gave 2 false of 1024 (docs/estimator.md, Verdicts).
    rough_worn_stop_frac: float = 0.20
    worn_rough: float = 0.75
    # EMA of the 1 s health estimates over 16 solves (was 8): |err| p95 0.052 -> 0.049 on
    # the 24-run grid, same confirmations, no false WORN (docs/estimator.md)
    h_ema_shift: int = 4
    # Top-mount bush in series with the damper (nominal part data): the strut force is the
    # damper force through (1 + tau_b s) / (1 + tau s), tau = (c0 + c_bush) / k_bush,
    # tau_b = c_bush / k_bush (linearised series impedance). None: rigid mount.
    topmount_k_n_per_m: float | None = 2_000_000.0
    topmount_c_ns_per_m: float = 3_000.0
    worn: float = 0.80
    ok: float = 0.85


def nominal_force_n(v_mps: np.ndarray, vd: VehicleData) -> np.ndarray:
    """Nominal damper force (compression positive), linear interpolation, extrapolated."""
    vt = np.concatenate([[0.0], vd.velocity_mps])
    fc = np.concatenate([[0.0], vd.compression_n])
    fr = np.concatenate([[0.0], vd.rebound_n])
    v = np.asarray(v_mps, float)
    av = np.abs(v)

    def interp(tab: np.ndarray) -> np.ndarray:
        out = np.interp(av, vt, tab)
        hi = av > vt[-1]
        out[hi] = tab[-1] + (av[hi] - vt[-1]) * (tab[-1] - tab[-2]) / (vt[-1] - vt[-2])
        return out

    return np.where(v >= 0, interp(fc), -interp(fr))


def jacking_force_n(sigma_mps: np.ndarray, vd: VehicleData) -> np.ndarray:
    """-E[F_nom(v)] for v ~ N(0, sigma): the mean downward pull of the nominal damper (N),
    by numerical integration over +-8 sigma."""
    u = np.linspace(-8.0, 8.0, 4001)
    w = np.exp(-0.5 * u * u)
    w /= w.sum()
    return np.array([-float(np.sum(w * nominal_force_n(u * s, vd))) for s in
                     np.atleast_1d(np.asarray(sigma_mps, float))])


def linear_slope_ns_per_m(vd: VehicleData) -> float:
    """c0: least-squares slope of the nominal curve for a 0.06 m/s rms Gaussian velocity."""
    v = np.linspace(-0.25, 0.25, 2001)
    w = np.exp(-0.5 * (v / 0.06) ** 2)
    return float(np.sum(w * v * nominal_force_n(v, vd)) / np.sum(w * v * v))


def design(vd: VehicleData | None = None) -> Calibration:
    vd = vd or VehicleData()
    c0 = linear_slope_ns_per_m(vd)
    b, a = signal.butter(2, vd.lp_hz, fs=FS_HZ)
    post = 1
    sc = float(1 << (31 - post))
    lp = tuple(int(round(x * sc)) for x in (b[0], b[1], b[2], -a[1], -a[2]))
    # Remainder table in q8v: R(v) = (F(v) - c0 v) / c0, at the curve's breakpoints.
    vt = np.concatenate([[0.0], vd.velocity_mps])
    vq = np.round(vt / MPS_PER_Q8V).astype(np.int64)
    vsec = vq * MPS_PER_Q8V
    rc = (nominal_force_n(vsec, vd) - c0 * vsec) / c0 / MPS_PER_Q8V
    rr = -(nominal_force_n(-vsec, vd) + c0 * vsec) / c0 / MPS_PER_Q8V  # value at -v, sign +
    def slopes(r: np.ndarray) -> list[int]:
        s = np.diff(r) / np.diff(vq)
        s = np.concatenate([s, [s[-1]]])
        return [int(round(x * 65536)) for x in s]
    reg_x, reg_d = 7, 2
    ks = np.array(vd.ks_n_per_m)
    gain_h = ks * T_S * 2.0 ** (reg_x - reg_d) / c0
    ms_gain = ks * T_S * T_S * 2.0 ** reg_x / 2.0  # ms = ms_gain / theta_X (per corner)
    bush = bush_q30(vd, c0)
    travel_per_kg = GRAVITY_MPS2 / ks / M_PER_Q8X
    fric_gain = (1 << 14) / (vd.friction_v0_mps / MPS_PER_Q8V)
    sig = [*vd.rh_jack_sigma_mps, vd.rh_jack_sigma_full_mps, vd.rh_jack_sigma_zero_mps]
    jack_v = np.round(np.array(sig) / MPS_PER_Q8V).astype(np.int64)
    jack_cn = np.round(jacking_force_n(jack_v * MPS_PER_Q8V, vd) * 100.0).astype(np.int64)
    jack_cn[-1] = 0
    jack_slope = np.diff(jack_cn) / np.diff(jack_v)
    jack_slope_q24 = [int(round(x * (1 << 24))) for x in [*jack_slope, 0.0]]
    return Calibration(
        sample_rate_hz=FS_HZ,
        bp_shift=vd.bp_shift,
        in_shift=IN_SHIFT,
        lp_stage_q31=lp,  # type: ignore[arg-type]
        lp_post_shift=post,
        vel_shift_start=5,
        vel_shift_final=vd.vel_shift_final,
        vel_gear_ticks=200,
        reg_shift_x=reg_x,
        reg_shift_d=reg_d,
        reg_shift_f=0,
        reg_shift_a=1,
        reg_limit=(1 << 21) - 1,
        rem_v_q8v=tuple(int(x) for x in vq),
        rem_comp_q8v=tuple(int(round(x)) for x in rc),
        rem_reb_q8v=tuple(int(round(x)) for x in rr),
        rem_slope_comp_q16=tuple(slopes(rc)),
        rem_slope_reb_q16=tuple(slopes(rr)),
        fric_gain_q16=int(round(fric_gain * 65536)),
        solve_period_ticks=200,
        forget_shift=6,
        ridge_q30=1 << 10,
        warmup_ticks=12 * FS_HZ,
        holdoff_ticks=FS_HZ,
        stop_holdoff_ticks=vd.stop_holdoff_ticks,
        load_gate_min_est=vd.load_gate_min_est,
        health_gain_q16=tuple(int(round(g * 65536)) for g in gain_h),  # type: ignore[arg-type]
        ms_design_kg=tuple(int(round(m)) for m in vd.ms_design_kg),  # type: ignore[arg-type]
        ms_gain_q16=tuple(int(round(g * 65536)) for g in ms_gain),  # type: ignore[arg-type]
        travel_per_kg_q8x=tuple(int(round(t)) for t in travel_per_kg),  # type: ignore[arg-type]
        stop_gate_travel_q8x=tuple(int(round(vd.stop_gate_travel_m / M_PER_Q8X)) for _ in range(4)),  # type: ignore[arg-type]
        stop_margin_q8x=int(round(vd.stop_margin_m / M_PER_Q8X)),
        ms_floor_kg=tuple(int(round(m)) for m in vd.ms_floor_kg),  # type: ignore[arg-type]
        ms_worn_ref_kg=tuple(int(round(m)) for m in vd.ms_worn_ref_kg),  # type: ignore[arg-type]
        ms_min_kg=tuple(int(round(m)) for m in vd.ms_min_kg),  # type: ignore[arg-type]
        ms_stiff_min_kg=tuple(int(round(m)) for m in vd.ms_stiff_min_kg),  # type: ignore[arg-type]
        ms_worn_ref_stiff_kg=tuple(  # type: ignore[arg-type]
            int(round(m)) for m in vd.ms_worn_ref_stiff_kg),
        ms_max_kg=tuple(int(round(m)) for m in vd.ms_max_kg),  # type: ignore[arg-type]
        wheel_clip_raw=32000,
        body_clip_raw=32000,
        flat_clip_min_raw=8191,  # the +4 g full-scale code: a 4, 8 or 16 g part clipping
        vrel_min_q8v=int(round(vd.vrel_min_mps / MPS_PER_Q8V)),
        vrel_rms_shift=10,
        vrel_out_gain_q16=int(round(MPS_PER_Q8V * 1000 * 64 * 65536)),
        worn_q15=int(round(vd.worn * 32768)),
        ok_q15=int(round(vd.ok * 32768)),
        h_ema_shift=vd.h_ema_shift,
        conf_min_halfpct=160,
        conf_spread_ref_q15=int(round(0.10 * 32768)),
        conf_ticks_full=60 * FS_HZ,
        rough_ticks_hold=10 * FS_HZ,
        rough_stop_frac_q15=int(round(vd.rough_stop_frac * 32768)),
        rough_worn_stop_frac_q15=int(round(vd.rough_worn_stop_frac * 32768)),
        worn_rough_q15=int(round(vd.worn_rough * 32768)),
        rh_ema_shift=vd.rh_ema_shift,
        rh_min_samples=vd.rh_min_samples,
        rh_kg_per_raw_q16=tuple(  # type: ignore[arg-type]
            int(round(k * vd.ride_height_lsb_m / GRAVITY_MPS2 * 65536)) for k in ks),
        rh_stop_kg_per_raw_q16=tuple(int(round(  # type: ignore[arg-type]
            vd.bumpstop_soft_n_per_m * vd.ride_height_lsb_m / GRAVITY_MPS2 * 65536))
            for _ in range(4)),
        rh_contact_raw=tuple(int(round(  # type: ignore[arg-type]
            vd.bumpstop_free_travel_m / vd.ride_height_lsb_m)) for _ in range(4)),
        rh_max_raw=tuple(int(round(  # type: ignore[arg-type]
            vd.rh_max_m / vd.ride_height_lsb_m)) for _ in range(4)),
        rh_floor_q15=int(round(vd.rh_floor * 32768)),
        rh_ref_q15=int(round(vd.rh_ref * 32768)),
        rh_ref_share_q15=int(round(vd.rh_ref_share * 32768)),
        rh_vs_est_min_q15=int(round(vd.rh_vs_est_min * 32768)),
        rh_lr_max_raw=int(round(vd.rh_lr_max_m / vd.ride_height_lsb_m)),
        rh_jack_v_q8v=tuple(int(x) for x in jack_v),
        rh_jack_force_cn=tuple(int(x) for x in jack_cn),
        rh_jack_slope_q24=tuple(jack_slope_q24),
        rh_raw_per_cn_q16=tuple(int(round(  # type: ignore[arg-type]
            0.01 / k / vd.ride_height_lsb_m * 65536)) for k in ks),
        rh_jack_fade_raw=int(round(vd.rh_jack_fade_m / vd.ride_height_lsb_m)),
        rh_hinge_near_raw=int(round(vd.rh_hinge_near_m / vd.ride_height_lsb_m)),
        rh_hinge_q8x_per_raw=int(round(vd.ride_height_lsb_m / M_PER_Q8X)),
        cpl_d_gain_q16=(int(round(65536 / gain_h[2])), int(round(65536 / gain_h[0]))),
        bush_b0_q30=bush[0],
        bush_b1_q30=bush[1],
        bush_na1_q30=bush[2],
    )


def bush_q30(vd: VehicleData, c0_ns_per_m: float) -> tuple[int, int, int]:
    """The top-mount lead-lag (1 + tau_b s) / (1 + tau s), bilinear at 200 Hz, as Q30
    (b0, b1, -a1), rounded so that the DC gain is exactly 1 (b0 + b1 = 1 - (-a1))."""
    if vd.topmount_k_n_per_m is None:
        return (1 << 30, 0, 0)
    tau_b = vd.topmount_c_ns_per_m / vd.topmount_k_n_per_m
    tau = (c0_ns_per_m + vd.topmount_c_ns_per_m) / vd.topmount_k_n_per_m
    b, a = signal.bilinear([tau_b, 1.0], [tau, 1.0], fs=FS_HZ)
    one = 1 << 30
    na1 = int(round(-a[1] * one))
    b0 = int(round(b[0] * one))
    return (b0, one - na1 - b0, na1)
