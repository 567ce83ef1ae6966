"""The bumpstop hinge regressor: which corners get it, and what it does to a corner on its stop.

Expectations: the hinge input is the held ride value's compression beyond the stop's first
contact (thesis 3.3: 27 mm free travel; RIDE_HEIGHT 0.05 mm per raw count), only for corners
whose settled ride mean is within 10 mm of that contact or beyond it; on the plant, the
damper health of a heavy front resting on its soft bumpstop is read against the plant's
true health, with the hinge and with the hinge switched off (rh_hinge_q8x_per_raw = 0).
"""

from __future__ import annotations

import dataclasses

import pytest

from ecu.calibration_io import load_calibration
from ecu.core.calibration import Calibration
from ecu.core.estimator import NO_VERDICT_LOAD, OK, WORN, DamperEstimator
from plant.scenario import Scenario
from plant.sim import SimResult, run
from tests.estimator_drive import drive
from tools.evaluation.ecurun import run_ecu

CAL = load_calibration()
LSB_M = 0.00005
CONTACT_RAW = round(0.027 / LSB_M)  # 540
NEAR_RAW = round(0.010 / LSB_M)  # 200
FS = 200
HEAVY_TRUTH = (0.7, 1.0, 0.9, 0.9)


def _settled(mean_raw: int, held_raw: int) -> DamperEstimator:
    est = DamperEstimator(CAL)
    for _ in range(CAL.rh_min_samples + 10):
        for c in range(4):
            est._ride(c, mean_raw)
    est.rh_held_s16 = [held_raw] * 4
    return est


def test_the_calibration_puts_the_hinge_at_the_stop_contact() -> None:
    assert CAL.rh_contact_raw == (CONTACT_RAW,) * 4
    assert CAL.rh_hinge_near_raw == NEAR_RAW
    # one raw count of travel in the unit of the spring regressor's input (q8x)
    m_per_q8x = 9.80665 * 16.0 / 32768.0 / 200.0 ** 2 / 256.0
    assert abs(CAL.rh_hinge_q8x_per_raw * m_per_q8x - LSB_M) < 1e-4 * LSB_M


def test_only_corners_resting_near_their_stop_get_the_hinge() -> None:
    jack_margin = 3  # raw counts: the damper-jacking correction fades out near the contact
    near = _settled(CONTACT_RAW - NEAR_RAW + jack_margin + 1, CONTACT_RAW + 60)
    assert [near._hinge_raw(c) for c in range(4)] == [60] * 4
    on_stop = _settled(CONTACT_RAW + 100, CONTACT_RAW + 150)
    assert [on_stop._hinge_raw(c) for c in range(4)] == [150] * 4
    # the held value above the contact is the only part counted
    assert _settled(CONTACT_RAW + 100, CONTACT_RAW - 30)._hinge_raw(0) == 0
    # a corner whose mean is further than 10 mm from the contact has no hinge term
    far = _settled(CONTACT_RAW - NEAR_RAW - 40, CONTACT_RAW + 60)
    assert [far._hinge_raw(c) for c in range(4)] == [0] * 4
    # nor one whose mean has not settled (no ride values averaged yet)
    fresh = DamperEstimator(CAL)
    fresh.rh_held_s16 = [CAL.rh_contact_raw[0] + 60] * 4
    assert fresh._hinge_raw(0) == 0


def test_a_corner_resting_on_its_stop_is_judged_at_the_heaviest_load() -> None:
    """A settled ride mean at or beyond the stop's first contact (27 mm): the corner is heavy
    by an amount that depends on the soft stop's rate, which the ECU can only assume."""
    inside = _settled(CONTACT_RAW - 5, CONTACT_RAW)
    on_stop = _settled(CONTACT_RAW + 5, CONTACT_RAW)
    assert not inside._rh_on_stop(0) and on_stop._rh_on_stop(0)
    assert on_stop.ride_load_kg(0) == 0  # beyond rh_max_raw (24 mm): no load from it either
    assert not DamperEstimator(CAL)._rh_on_stop(0)  # no settled mean yet


def _final(r: SimResult, cal: Calibration) -> tuple[list[float], list[int]]:
    est = drive(r, cal)[0]
    return [h / 32768.0 for h in est.h_ema_uq15], list(est.state)


@pytest.fixture(scope="module")
def heavy_fronts() -> SimResult:
    return run(Scenario(road_class="C", speed_kph=60.0, duration_s=240.0, seed=1, model="full",
                        sensor="mems", health=HEAVY_TRUTH, friction_n=50.0,
                        load_kg=(650.0, 650.0, 480.0, 480.0)))


def test_a_heavy_front_on_its_stop_is_read_at_its_true_health_with_the_hinge(
        heavy_fronts: SimResult) -> None:
    """650 kg fronts rest at their soft bumpstop's first contact (29 mm of nominal static
    travel on the 28 N/mm spring from the 566 kg design, against 27 mm free travel; the
    ride means settle at 26.3 and 27.2 mm). Without the hinge the stop stiffens the spring
    term: both fronts read low (0.64 and 0.84 for 0.7 and 1.0), the load reads light and
    neither gets a verdict. With it: within 0.08 of the truth (FL reads 0.77, on the safe
    side), FL (0.7) a service damper. FR (1.0) gets no verdict, not OK: both ride means lie
    beyond rh_max_raw (24 mm), where a corner is judged only for WORN. (FL's ride mean
    settles 0.7 mm short of the contact, so it is judged at its load estimate, not at the
    heaviest load as a corner on its stop is.)"""
    r = heavy_fronts
    truth = HEAVY_TRUTH
    h_on, st_on = _final(r, CAL)
    h_off, st_off = _final(r, dataclasses.replace(CAL, rh_hinge_q8x_per_raw=0))
    for c in (0, 1):
        assert abs(h_on[c] - truth[c]) <= 0.08, (c, h_on)
        assert h_off[c] - truth[c] < -0.05, (c, h_off)
        assert st_off[c] == NO_VERDICT_LOAD
    assert h_off[1] - truth[1] < -0.12
    assert st_on[0] == WORN and st_on[1] == NO_VERDICT_LOAD
    # the rear axle has no corner near its stop: the same estimate either way
    assert h_on[2:] == h_off[2:]


def test_a_healthy_front_at_its_stop_gets_no_verdict_and_no_load_dtc(
        heavy_fronts: SimResult) -> None:
    """Through the whole core (estimator and DTC manager): the healthy 650 kg front, its ride
    mean beyond rh_max_raw, is never reported OK, and its reading light is the stop's doing,
    not a load fault: no load DTC. The worn front gets its service damper; the 480 kg rear
    corners (h = 0.9), far from their stops, are reported OK."""
    trace = run_ecu(heavy_fronts)
    assert not (trace.state[:, 1] == OK).any()
    assert (trace.state[-60:, 1] == NO_VERDICT_LOAD).all()
    assert trace.load_dtc_confirmed is not None and not trace.load_dtc_confirmed.any()
    assert trace.damper_dtc_status[-1, 0] & 0x08  # confirmedDTC
    assert (trace.state[-1, 2:] == OK).all()


def test_ride_heights_reading_compressed_give_no_false_service_damper() -> None:
    """A ride-height sensor reading 35 mm too compressed puts a 620 kg corner (8 mm from its
    stop) apparently 27 mm into it: the hinge then sees the whole travel, a second spring
    term. Every damper at h = 0.9 (100 N friction): never WORN, whether every sensor, one
    sensor or one axle's pair is off."""
    r = run(Scenario(road_class="C", speed_kph=70.0, duration_s=150.0, seed=14, model="full",
                     sensor="mems", health=(0.9, 0.9, 0.9, 0.9),
                     load_kg=(620.0, 620.0, 526.0, 526.0), friction_n=100.0))
    for offset in (700, (700, 0, 0, 0), (0, 0, 700, 700)):
        states = drive(r, CAL, offset, FS)[1]
        assert not (states == WORN).any(), f"ride offset {offset} raw: a false WORN"
