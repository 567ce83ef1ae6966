"""The ECU's corner load from the ride height, against the static curve written out by hand.

Expectation: load = design + travel * Ks / g on the spring, plus travel beyond first contact
* k_stop / g on the soft bumpstop stage (thesis 3.3: 27 mm free travel; 60 N/mm part data),
with RIDE_HEIGHT's 0.05 mm per raw count.
"""

from __future__ import annotations

import numpy as np
import pytest

from ecu.calibration_design import GRAVITY_MPS2, VehicleData, design
from ecu.core.estimator import DamperEstimator

VD = VehicleData(rh_max_m=0.065)  # the static curve up into the soft bumpstop stage
CAL = design(VD)
LSB_M = 0.00005


def _settled(raw_by_corner: tuple[int, int, int, int], n: int = 2000) -> DamperEstimator:
    est = DamperEstimator(CAL)
    for _ in range(n):
        for c, r in enumerate(raw_by_corner):
            est._ride(c, r)
    return est


def _static_load_kg(c: int, travel_m: float) -> float:
    m = VD.ms_design_kg[c] + VD.ks_n_per_m[c] * travel_m / GRAVITY_MPS2
    return m + VD.bumpstop_soft_n_per_m * max(travel_m - VD.bumpstop_free_travel_m, 0.0) / (
        GRAVITY_MPS2)


@pytest.mark.parametrize("travel_mm", [-20.0, -5.0, 0.0, 12.5, 26.0, 35.0, 60.0])
def test_a_settled_ride_height_gives_the_static_load(travel_mm: float) -> None:
    raw = round(travel_mm * 1e-3 / LSB_M)
    est = _settled((raw, raw, raw, raw))
    for c in range(4):
        expected = _static_load_kg(c, raw * LSB_M)
        assert est.ride_load_kg(c) == pytest.approx(expected, abs=1.0)


def test_the_mean_follows_a_moving_ride_height_and_converges() -> None:
    """A ride height oscillating +-15 mm about 10 mm reads the load of 10 mm."""
    est = DamperEstimator(CAL)
    for i in range(4000):
        r = 200 + (300 if i % 2 else -300)
        est._ride(0, r)
        est._ride(1, 200)
    assert est.ride_load_kg(0) == pytest.approx(_static_load_kg(0, 200 * LSB_M), abs=1.5)


def test_an_axle_whose_two_ride_heights_disagree_gives_no_load() -> None:
    """One faulty sensor: left and right differ by more than rh_lr_max_raw (15 mm)."""
    lim = CAL.rh_lr_max_raw
    est = _settled((0, lim, 0, lim + 1))
    assert est.ride_load_kg(0) > 0 and est.ride_load_kg(1) > 0
    assert est.ride_load_kg(2) == 0 and est.ride_load_kg(3) == 0
    est = _settled((0, 0, 0, 0))
    est.rh_n_u16[1] = CAL.rh_min_samples - 1  # the partner not settled yet
    assert est.ride_load_kg(0) == 0


def test_the_shipped_calibration_uses_the_spring_part_only() -> None:
    """Shipped: no ride load from 24 mm of travel on (3 mm before the stop's first contact,
    whose soft-stage rate is the least known part of the curve)."""
    est = DamperEstimator(design())
    for _ in range(2000):
        for c in range(4):
            est._ride(c, 479 if c < 2 else 480)
    assert est.ride_load_kg(0) == pytest.approx(_static_load_kg(0, 479 * LSB_M), abs=1.0)
    assert est.ride_load_kg(2) == 0


def test_no_load_before_enough_values_nor_in_the_hard_stage_nor_implausibly_light() -> None:
    est = _settled((0, 0, 0, 0), n=CAL.rh_min_samples - 1)
    assert est.ride_load_kg(0) == 0
    est._ride(0, 0)
    est._ride(1, 0)
    assert est.ride_load_kg(0) == pytest.approx(VD.ms_design_kg[0], abs=1.0)
    hard = round(VD.rh_max_m / LSB_M)
    assert _settled((hard, hard, hard, hard)).ride_load_kg(0) == 0
    # 60 mm extended: 566 - 171 kg, below the plausible 430 kg
    assert _settled((-1200,) * 4).ride_load_kg(0) == 0
    # a clean load estimate of 620 kg (stiffening only lowers it) against a ride height
    # that says 566 kg: the sensor reads light, not used
    est = _settled((0, 0, 0, 0))
    est.ms_est_kg[0] = 620
    assert est.ride_load_kg(0) == 0
    # ... for the references; the reported health still comes down to it
    assert est.ride_static_load_kg(0) == pytest.approx(VD.ms_design_kg[0], abs=1.0)
    est.ms_est_kg[0] = 590
    assert est.ride_load_kg(0) == pytest.approx(VD.ms_design_kg[0], abs=1.0)


def test_the_ride_load_is_only_averaged_while_the_suspension_moves() -> None:
    """Through step(): with no relative motion (a standstill), fresh ride heights are not
    averaged (strut friction holds the body anywhere in its hysteresis band)."""
    est = DamperEstimator(CAL)
    rest = 2048
    for _ in range(4 * CAL.rh_min_samples):
        est.step((rest,) * 4, (rest,) * 4, (True,) * 4, (100,) * 4, (True,) * 4)
    assert est.rh_n_u16 == [0, 0, 0, 0]
    assert est.ride_load_kg(0) == 0


# ---- damper jacking ------------------------------------------------------------------
def _gaussian_jacking_n(sigma_mps: float) -> float:
    """-E[F(v)], v ~ N(0, sigma), for the thesis table (linear from 0, extrapolated), by
    adaptive quadrature: independent of the design's fixed-grid sum."""
    from scipy import integrate

    vt = (0.0, *VD.velocity_mps)

    def force(v: float) -> float:
        tab = (0.0, *(VD.compression_n if v >= 0 else VD.rebound_n))
        a = abs(v)
        i = min(max(next((k for k in range(1, len(vt)) if vt[k] >= a), len(vt) - 1), 1),
                len(vt) - 1)
        f = tab[i - 1] + (a - vt[i - 1]) * (tab[i] - tab[i - 1]) / (vt[i] - vt[i - 1])
        return f if v >= 0 else -f

    pdf = lambda v: np.exp(-0.5 * (v / sigma_mps) ** 2) / (sigma_mps * np.sqrt(2 * np.pi))  # noqa: E731
    pts = sorted({*vt, *(-x for x in vt)})
    val, _ = integrate.quad(lambda v: force(v) * pdf(v), -10 * sigma_mps, 10 * sigma_mps,
                            points=[p for p in pts if abs(p) < 10 * sigma_mps], limit=200)
    return -val


def test_the_jacking_table_is_the_gaussian_mean_damper_force() -> None:
    """Up to rh_jack_sigma_full the table holds -E[F_nom(v)] (cN) at its breakpoints; then
    it falls to 0 at rh_jack_sigma_zero and stays there (last slope 0)."""
    from ecu.calibration_design import MPS_PER_Q8V

    cal = design(VehicleData())
    v, f, s = cal.rh_jack_v_q8v, cal.rh_jack_force_cn, cal.rh_jack_slope_q24
    for vq, fc in zip(v[1:-1], f[1:-1], strict=True):
        assert fc / 100.0 == pytest.approx(_gaussian_jacking_n(vq * MPS_PER_Q8V), abs=0.3)
    assert f[0] == 0 and f[-1] == 0 and s[-1] == 0
    assert v[-2] * MPS_PER_Q8V == pytest.approx(VehicleData().rh_jack_sigma_full_mps, rel=1e-6)
    # Analytic at small sigma (all but 6e-7 of the velocities within the first, linear
    # segment: slopes c_c = 284 / 0.05, c_r = 421 / 0.05): J = (c_r - c_c) sigma / sqrt(2 pi).
    # Rebound is stronger than compression, so the damper pulls the corner down.
    sigma = v[1] * MPS_PER_Q8V
    c_c, c_r = VD.compression_n[0] / VD.velocity_mps[0], VD.rebound_n[0] / VD.velocity_mps[0]
    assert f[1] / 100.0 == pytest.approx((c_r - c_c) * sigma / np.sqrt(2 * np.pi), abs=0.02)


def _settled_moving(raw: int, sigma_mps: float, n: int = 2000) -> DamperEstimator:
    from ecu.calibration_design import MPS_PER_Q8V

    est = DamperEstimator(design(VehicleData()))
    est.vrel_rms_q8v = [round(sigma_mps / MPS_PER_Q8V)] * 4
    for _ in range(n):
        for c in range(4):
            est._ride(c, raw)
    return est


@pytest.mark.parametrize("sigma_mps", [0.02, 0.05, 0.1, 0.15])
def test_a_ride_height_while_driving_loses_the_damper_jacking(sigma_mps: float) -> None:
    """Far from the stop (5 mm of travel) the load is the static load of the travel minus
    -E[F_nom] / Ks: the same corner load at every velocity spread."""
    raw = 100
    est = _settled_moving(raw, sigma_mps)
    for c in range(4):
        travel_m = raw * LSB_M - _gaussian_jacking_n(sigma_mps) / VD.ks_n_per_m[c]
        assert est.ride_load_kg(c) == pytest.approx(_static_load_kg(c, travel_m), abs=1.0)
        assert est.ride_load_kg(c) < _static_load_kg(c, raw * LSB_M) - 2.0


def test_the_jacking_correction_fades_out_towards_the_stop_and_on_rough_roads() -> None:
    """Mean travel within rh_jack_fade of the contact: the correction scales with the room
    left (the stop pushes back); at or past the contact, and beyond rh_jack_sigma_zero,
    none."""
    vd = VehicleData()
    cal = design(vd)
    contact = cal.rh_contact_raw[0]
    sigma = 0.1
    full_m = _gaussian_jacking_n(sigma) / VD.ks_n_per_m[0]
    for room_raw in (cal.rh_jack_fade_raw // 2, cal.rh_jack_fade_raw // 4):
        # the settled EMA mean x satisfies x = r - jack * (contact - x) / fade
        jack_raw = full_m / LSB_M
        r = contact - room_raw + jack_raw * room_raw / cal.rh_jack_fade_raw
        est = _settled_moving(round(r), sigma, 4000)
        x = est.rh_acc_s32[0] / 2 ** cal.rh_ema_shift
        assert x == pytest.approx(contact - room_raw, abs=1.5)
    est = _settled_moving(contact + 20, sigma)
    assert est.rh_acc_s32[0] >> cal.rh_ema_shift == contact + 20
    est = _settled_moving(100, vd.rh_jack_sigma_zero_mps + 0.05)
    assert est.rh_acc_s32[0] >> cal.rh_ema_shift == 100


def test_on_a_plant_drive_the_corrected_ride_load_is_the_true_load() -> None:
    """Class C at 80 km/h, design loads, an ideal ride sensor: the mean travel while
    driving exceeds the static travel (0) by the jacking; the ECU's ride load is the design
    load within 1.5 %, where the uncorrected mean would read 2-5 % heavy."""
    from dataclasses import replace

    from plant.ride_height import RideHeightSpec
    from plant.scenario import Scenario
    from plant.sim import run
    from tools.evaluation.ecurun import ride_inputs

    r = run(Scenario(road_class="C", speed_kph=80.0, duration_s=100.0, seed=4, sensor="mems",
                     friction_n=50.0, ride_height_spec=RideHeightSpec.ideal()))
    body = np.stack([r.body_raw[c] for c in r.corners], 1).tolist()
    wheel = np.stack([r.wheel_raw[c] for c in r.corners], 1).tolist()
    rides = ride_inputs(r, len(body))
    assert rides is not None
    ride, fresh = rides[0].tolist(), rides[1].tolist()
    cal = design(VehicleData())
    flat = replace(cal, rh_jack_force_cn=(0,) * len(cal.rh_jack_force_cn),
                   rh_jack_slope_q24=(0,) * len(cal.rh_jack_slope_q24))
    loads = []
    for c_ in (cal, flat):
        est = DamperEstimator(c_)
        for n in range(len(body)):
            est.step(tuple(body[n]), tuple(wheel[n]), (True,) * 4, tuple(ride[n]),
                     tuple(fresh[n]))
        loads.append([est.ride_load_kg(c) / VD.ms_design_kg[c] - 1.0 for c in range(4)])
    corrected, plain = np.array(loads)
    assert np.all(np.abs(corrected) < 0.015), corrected
    assert np.all(plain > 0.02) and np.all(plain < 0.05), plain


def test_an_impossible_jacking_table_is_rejected() -> None:
    from dataclasses import replace

    cal = design(VehicleData())
    with pytest.raises(ValueError, match="jacking"):
        replace(cal, rh_jack_slope_q24=(*cal.rh_jack_slope_q24[:-1], 5))
    with pytest.raises(ValueError, match="jacking"):
        replace(cal, rh_jack_fade_raw=0)
    with pytest.raises(ValueError, match="does not join"):
        replace(cal, rh_jack_force_cn=(*cal.rh_jack_force_cn[:3], 90000,
                                       *cal.rh_jack_force_cn[4:]))
    with pytest.raises(ValueError, match="rh_jack_v_q8v"):
        replace(cal, rh_jack_v_q8v=(1, *cal.rh_jack_v_q8v[1:]))


# ---- the WORN health's share of the ride-load rescaling ------------------------------
@pytest.mark.parametrize("h_q15,load_kg,ms_kg", [(26214, 566, 430), (29491, 480, 455),
                                                   (19661, 640, 300), (32768, 566, 566),
                                                   (30000, 500, 560), (60000, 700, 350)])
@pytest.mark.parametrize("share", [0.8, 1.0, 0.5])
def test_the_worn_health_gets_its_share_of_the_load_factor(h_q15: int, load_kg: int,
                                                            ms_kg: int, share: float) -> None:
    """h * (1 + share * (load / ms - 1)) where the load estimate reads light, else h; the
    full share is the plain rescaling h * load / ms. Saturates to u16. Against the real
    formula (Q15 rounding: a few counts)."""
    from ecu.core.estimator import _raise_share_to_load, _raise_to_load

    share_q15 = round(share * 32768)
    got = _raise_share_to_load(h_q15, load_kg, ms_kg, share_q15)
    factor = 1.0 + share * (load_kg / ms_kg - 1.0) if ms_kg < load_kg else 1.0
    assert got == pytest.approx(min(h_q15 * factor, 65535), abs=3)
    if share_q15 == 32768:
        assert got == _raise_to_load(h_q15, load_kg, ms_kg)
    assert h_q15 <= got <= max(h_q15, _raise_to_load(h_q15, load_kg, ms_kg))
