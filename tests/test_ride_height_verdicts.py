"""Damper verdicts with and without the ride-height input, on the project's plant.

Without a ride height the WORN decision must hold at the heaviest plausible load (the
fixed references), so a correctly read corner at or below its design load can stay OK.
With it, the corner is judged at the load its ride height gives. A ride-height sensor that
reads light must not turn a healthy damper into a "service damper".
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ecu.calibration_io import load_calibration
from ecu.core.estimator import WORN
from plant.batch import run_batch
from plant.scenario import Scenario
from plant.sim import SimResult, run
from tests.estimator_drive import drive
from tools.evaluation.campaign import ecu_view, select, suite_runs

CAL = load_calibration()
FS = 200


def _states(r: SimResult, ride_offset_raw: int | tuple[int, ...] | None) -> np.ndarray:
    """States after every 1 s window; ride_offset_raw (per corner or all) added to the ride
    heights; None: no ride-height input."""
    return drive(r, CAL, ride_offset_raw, FS)[1]


def test_a_rear_at_design_load_with_h_075_is_worn_with_its_ride_height() -> None:
    """The case tests/test_estimator_plant.py keeps as a strict xfail without ride height:
    RL at its 480 kg design load, h = 0.75, read correctly but lifted above 0.80 by the
    507 kg reference. With the ride height it is judged at its own load."""
    r = run(Scenario(road_class="B", speed_kph=80.0, duration_s=150.0, seed=3, model="full",
                     sensor="mems", health=(1.0, 0.7, 0.75, 0.9), friction_n=50.0))
    assert r.ride_raw, "the plant's cars have ride-height sensors by default"
    with_ride = _states(r, 0)
    without = _states(r, None)
    assert with_ride[-1, 2] == WORN and with_ride[-1, 1] == WORN
    assert without[-1, 2] != WORN
    for states in (with_ride, without):
        assert not (states[:, 0] == WORN).any() and not (states[:, 3] == WORN).any()


def test_a_ride_height_sensor_reading_light_gives_no_false_service_damper() -> None:
    """Every damper at h = 0.9, 620 kg fronts with 100 N friction (the spring term is
    stiffened, so the load estimate reads low). The ride heights read 20 mm too extended on
    every corner (57 kg light at the front), or one sensor reads 35 mm too extended (93 kg
    light at the rear, which without the left-right check gave 70 false WORN windows of
    150). The cross-checks must keep every corner out of WORN."""
    r = run(Scenario(road_class="C", speed_kph=70.0, duration_s=150.0, seed=14, model="full",
                     sensor="mems", health=(0.9, 0.9, 0.9, 0.9),
                     load_kg=(620.0, 620.0, 526.0, 526.0), friction_n=100.0))
    for offset in (0, -400, (0, 0, -700, 0), (-700, 0, 0, 0)):
        states = _states(r, offset)
        assert not (states == WORN).any(), f"ride offset {offset} raw: a false WORN"


@pytest.mark.xfail(strict=True, reason="known gap: both ride heights of an axle reading 35 mm "
                   "light on a friction-stiffened corner look like a light corner with a clean "
                   "spring term; a zero offset moves with the travel, so the ride-height "
                   "plausibility monitor (ecu/core/ride_monitor.py) passes it: it needs a "
                   "reference for the zero (docs/estimator.md, 'Ride-height plausibility')")
def test_both_ride_heights_of_an_axle_reading_light_give_no_false_service_damper() -> None:
    r = run(Scenario(road_class="C", speed_kph=70.0, duration_s=150.0, seed=14, model="full",
                     sensor="mems", health=(0.9, 0.9, 0.9, 0.9),
                     load_kg=(620.0, 620.0, 526.0, 526.0), friction_n=100.0))
    assert not (_states(r, -700) == WORN).any()


def test_a_load_estimate_reading_heavy_brings_the_reported_health_down_to_the_ride_load() -> None:
    """Campaign run full-116 (class C stop-and-go, MEMS sensors), cut to 200 s: the light
    547 kg front FL (h = 1.0) reads its load 7 % heavy, and h with it, by more than the
    references trust a lighter ride height (rh_vs_est_min_q15). The reported health still
    comes down by ride load / load estimate (with the previous rule it read 1.069); the
    WORN decision's health is not lowered."""
    spec = dataclasses.replace(select(suite_runs("full"), ["full-116"])[0], duration_s=200.0)
    assert spec.load_front_kg == 547.0 and spec.health[0] == 1.0
    est = drive(ecu_view(spec, run_batch([spec.scenario()], workers=1)[0]), CAL, 0)[0]
    static = est.ride_static_load_kg(0)
    assert static == pytest.approx(spec.load_front_kg, rel=0.02)
    assert est.ms_est_kg[0] * CAL.rh_vs_est_min_q15 > static << 15  # ...
    assert est.ride_load_kg(0) == 0  # ... so the references do not use it
    assert est.h_ema_uq15[0] / 32768 == pytest.approx(1.0, abs=0.02)
    assert est.hw_ema_uq15[0] - est.h_ema_uq15[0] > 0.05 * 32768


def test_the_worn_health_takes_part_of_the_ride_load_factor_closer_to_the_truth() -> None:
    """150 N strut friction on class B at 80 km/h (design loads, no stop contact): the
    friction stiffens the spring term, so every load estimate reads 7-14 % light, but it
    also adds to the damper term, so h reads less light than that. The WORN health raised by
    rh_ref_share_q15 of the ride-load factor lies closer to each corner's true health than
    the full rescaling (share 1) does; the healthy corners are never WORN, the worn ones are
    in most of the last 100 s."""
    r = run(Scenario(road_class="B", speed_kph=80.0, duration_s=200.0, seed=3, model="full",
                     sensor="mems", health=(0.9, 0.75, 0.75, 0.9), friction_n=150.0))
    truth = (0.9, 0.75, 0.75, 0.9)
    est, states = drive(r, CAL, 0, FS)
    full = drive(r, dataclasses.replace(CAL, rh_ref_share_q15=32768), 0, FS)[0]
    assert CAL.rh_ref_share_q15 < 32768
    for c in range(4):
        assert est.ride_load_kg(c) > est.ms_est_kg[c] * 1.05  # the load estimate reads light
        assert est.stop_frac_q15[c] <= CAL.rough_stop_frac_q15  # no stop contacts
        err = abs(est.hw_ema_uq15[c] / 32768 - truth[c])
        assert err < abs(full.hw_ema_uq15[c] / 32768 - truth[c]) - 0.005
    assert not (states[:, [0, 3]] == WORN).any()
    assert (states[-100:, [1, 2]] == WORN).mean(axis=0).min() > 0.6


@pytest.mark.xfail(strict=True, reason="known gap: a 698 kg front on class D at 134 km/h rides "
                   "pushed up by its bumpstop's contacts, so its ride load reads about 10 % "
                   "light (benchmarks/ride_stop_load.py); with the campaign's spring draw it "
                   "stays ROAD_TOO_ROUGH, with nominal springs the rough band judges it WORN "
                   "and confirms it (docs/estimator.md, 'The ride load on rough roads')")
def test_a_heavy_front_on_a_rough_road_with_nominal_springs_gets_no_false_service_damper() -> None:
    from tools.evaluation.campaign import run_one

    spec = dataclasses.replace(select(suite_runs("full"), ["full-102"])[0],
                               spring_scale_front=1.0, spring_scale_rear=1.0)
    assert (spec.load_front_kg, spec.health[0], spec.road_class) == (698.0, 0.95, "D")
    fl = run_one(spec, "full")["metrics"]["corners"][0]
    assert fl["corner"] == "FL"
    assert not fl["false_dtc"], f"FL confirmed at {fl['detect_distance_km']} km"


def test_the_same_heavy_front_with_its_drawn_springs_gets_no_false_service_damper() -> None:
    """Campaign run full-102 as drawn (front springs 1.005, rear 0.983): the FL damper
    (h = 0.95) is never confirmed; the xfail above is the same drive with nominal springs
    (the run's draw is checked here, where a change of it fails instead of xfailing)."""
    from tools.evaluation.campaign import run_one

    spec = select(suite_runs("full"), ["full-102"])[0]
    assert (spec.load_front_kg, spec.road_class, spec.speed_profile) == (698.0, "D", "134")
    assert (spec.spring_scale_front, spec.spring_scale_rear) == (1.005, 0.983)
    fl = run_one(spec, "full")["metrics"]["corners"][0]
    assert fl["corner"] == "FL" and fl["health_true"] == 0.95
    assert not fl["false_dtc"] and not fl["confirmed"]
