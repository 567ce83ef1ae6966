"""The ECU's corner load from the ride height, against the static curve written out by hand.

Expectation: load = design + travel * Ks / g on the spring, plus travel beyond first contact
* k_stop / g on the soft bumpstop stage (thesis 3.3: 27 mm free travel; 60 N/mm part data),
with RIDE_HEIGHT's 0.05 mm per raw count.
"""

from __future__ import annotations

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
