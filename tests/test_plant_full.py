"""Full vehicle: rest readings, symmetry, pitch and roll coupling, wheelbase delay."""

from __future__ import annotations

import numpy as np
import pytest

from dbc import ACCEL_LSB_MPS2
from plant.params import FRONT_CORNER, VehicleParams
from plant.road import RoadTrack, generate_track
from plant.scenario import CORNERS, RoadEvent, Scenario
from plant.sim import run

G = 9.80665
WHEELBASE = VehicleParams().wheelbase_m


def full(**kw) -> Scenario:
    base = dict(road_class="flat", duration_s=3.0, model="full", sensor="ideal")
    base.update(kw)
    return Scenario(**base)


def test_at_rest_every_accelerometer_reads_one_g() -> None:
    r = run(full(speed_kph=0.0, load_kg={"fl": 600.0, "rr": 450.0}))
    for c in CORNERS:
        np.testing.assert_array_equal(r.body_raw[c], round(G / ACCEL_LSB_MPS2))
        np.testing.assert_array_equal(r.wheel_raw[c], round(G / ACCEL_LSB_MPS2))
        np.testing.assert_allclose(r.body_mps2[c], G, atol=ACCEL_LSB_MPS2)


def test_pure_heave_gives_equal_corner_responses() -> None:
    r = run(full(rear=FRONT_CORNER, initial_body_offset_m=0.03, duration_s=2.0))
    ref = r.truth["body_accel_fl_mps2"]
    assert np.ptp(ref) > 1.0
    for c in CORNERS[1:]:
        np.testing.assert_allclose(r.truth[f"body_accel_{c}_mps2"], ref, atol=1e-9)
        np.testing.assert_allclose(r.truth[f"zu_{c}_m"], r.truth["zu_fl_m"], atol=1e-12)


def test_symmetric_bump_keeps_left_equal_right() -> None:
    bump = RoadEvent("bump", x_m=10.0, size_m=0.05, length_m=0.5)
    r = run(full(speed_kph=30.0, events=(bump,)))
    for left, right in (("fl", "fr"), ("rl", "rr")):
        np.testing.assert_allclose(r.truth[f"zs_{left}_m"], r.truth[f"zs_{right}_m"],
                                   atol=1e-12)
    assert np.ptp(r.truth["zs_fl_m"]) > 0.005


def test_full_with_unit_dynamic_index_equals_quarter_cars_on_symmetric_road() -> None:
    """Iyy = M a b, no roll input, no anti-roll bar effect: axles ride independently."""
    rough = generate_track("C", 60.0, seed=4)
    track = RoadTrack(rough.dx_m, rough.left_m, rough.left_m)  # identical tracks
    veh = VehicleParams(pitch_dynamic_index=1.0)
    kw = dict(road_class="C", track=track, speed_kph=50.0, duration_s=3.0, vehicle=veh)
    f = run(full(**kw))
    q = run(full(model="quarter", **kw))
    for c in CORNERS:
        a_f = f.truth[f"body_accel_{c}_mps2"]
        a_q = q.truth[f"body_accel_{c}_mps2"]
        assert np.std(a_q) > 0.1
        np.testing.assert_allclose(a_f, a_q, atol=1e-6 * np.ptp(a_q))


def test_left_pothole_excites_roll_and_rear_sees_it_a_wheelbase_later() -> None:
    kph = 36.0
    hole = RoadEvent("pothole", x_m=WHEELBASE + 5.0, size_m=0.04, length_m=0.4, side="left")
    r = run(full(speed_kph=kph, events=(hole,), duration_s=2.0, friction_n=0.0))
    t = r.time_s
    wl = np.abs(r.truth["wheel_accel_fl_mps2"] - G)
    wr = np.abs(r.truth["wheel_accel_fr_mps2"] - G)
    assert wl.max() > 10 * wr.max()  # the hole is under the left wheels only
    # Roll: the left body corner moves more than the right one; roll is as large as heave.
    zl, zr = r.truth["zs_fl_m"], r.truth["zs_fr_m"]
    assert np.ptp(zl) > 1.5 * np.ptp(zr) > 0
    al, ar = r.truth["body_accel_fl_mps2"], r.truth["body_accel_fr_mps2"]
    assert np.ptp(al) > 2 * np.ptp(ar)
    roll = zl - zr
    assert np.ptp(roll) > 0.5 * np.ptp(zl)
    # Front reaches the hole at 5 m, the rear WHEELBASE later.
    t_front = t[np.argmax(np.abs(r.truth["wheel_accel_fl_mps2"] - G))]
    t_rear = t[np.argmax(np.abs(r.truth["wheel_accel_rl_mps2"] - G))]
    v = kph / 3.6
    assert t_front == pytest.approx(5.0 / v, abs=0.05)
    assert t_rear - t_front == pytest.approx(WHEELBASE / v, abs=0.011)
    # Road seen by the rear is the front's, delayed by wheelbase / speed.
    lag = int(round(WHEELBASE / v * 200))
    np.testing.assert_allclose(r.truth["road_rl_m"][lag:], r.truth["road_fl_m"][:-lag],
                               atol=2e-3)


def test_anti_roll_bar_transfers_load_to_other_side() -> None:
    hole = RoadEvent("pothole", x_m=WHEELBASE + 5.0, size_m=0.04, length_m=0.4, side="left")
    no_arb = VehicleParams(arb_front_n_per_m=0.0, arb_rear_n_per_m=0.0)
    stiff = VehicleParams(arb_front_n_per_m=40_000.0, arb_rear_n_per_m=40_000.0)
    a = run(full(speed_kph=36.0, events=(hole,), duration_s=2.0, vehicle=no_arb))
    b = run(full(speed_kph=36.0, events=(hole,), duration_s=2.0, vehicle=stiff))
    # With a stiffer bar the right wheel feels more of the left-side hole.
    assert np.ptp(b.truth["zu_fr_m"]) > 1.3 * np.ptp(a.truth["zu_fr_m"])
