"""Ride-height sensor: the plant's design-relative suspension travel and the sensor model."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from dbc import codec
from plant import frames, sim
from plant.params import FRONT_CORNER, GRAVITY_MPS2, REAR_CORNER
from plant.ride_height import (
    NOMINAL_OFFSET_TOL_MM,
    RAW_MAX,
    RAW_MIN,
    RideHeightSensor,
    RideHeightSpec,
)
from plant.scenario import CORNERS, Scenario

G = 9.80665  # m/s^2, written out: the expectation does not borrow the plant's constant
HALF_LSB_MM = 0.025
KS = {"fl": FRONT_CORNER.ks_n_per_m, "fr": FRONT_CORNER.ks_n_per_m,
      "rl": REAR_CORNER.ks_n_per_m, "rr": REAR_CORNER.ks_n_per_m}
DESIGN = {"fl": FRONT_CORNER.ms_kg, "fr": FRONT_CORNER.ms_kg, "rl": REAR_CORNER.ms_kg,
          "rr": REAR_CORNER.ms_kg}


def at_rest(**kw) -> Scenario:
    base = {"road_class": "flat", "speed_kph": 30.0, "duration_s": 1.0, "seed": 4}
    base.update(kw)
    return Scenario(**base)


def test_gravity_constant_is_the_standard_one() -> None:
    assert GRAVITY_MPS2 == G


@pytest.mark.parametrize("model", ["quarter", "full"])
def test_design_car_at_rest_reads_zero(model: str) -> None:
    r = sim.run(at_rest(model=model, ride_height_spec=RideHeightSpec.ideal()))
    for c in CORNERS:
        np.testing.assert_allclose(r.truth[f"travel_{c}_m"], 0.0, atol=1e-9)
        assert np.all(r.ride_raw[c] == 0)


@pytest.mark.parametrize("model", ["quarter", "full"])
def test_load_above_and_below_design_reads_dm_g_over_ks(model: str) -> None:
    # front +60 kg, rear -45 kg per corner (left = right: the full car settles without
    # warping the body, so each spring alone carries its corner's load change)
    dm = {"fl": 60.0, "fr": 60.0, "rl": -45.0, "rr": -45.0}
    load = {c: DESIGN[c] + dm[c] for c in CORNERS}
    r = sim.run(at_rest(model=model, load_kg=load, ride_height_spec=RideHeightSpec.ideal()))
    for c in CORNERS:
        expect_m = dm[c] * G / KS[c]
        np.testing.assert_allclose(r.truth[f"travel_{c}_m"], expect_m, rtol=1e-6, atol=1e-9)
        read_mm = r.ride_raw[c].astype(float) * 0.05
        assert np.all(np.abs(read_mm - 1000 * expect_m) <= HALF_LSB_MM + 1e-9)
        assert (read_mm > 0).all() if dm[c] > 0 else (read_mm < 0).all()
    # the truth's zs/zu are relative to this car's own rest: they say nothing about the load
    np.testing.assert_allclose(r.truth["zs_fl_m"] - r.truth["zu_fl_m"], 0.0, atol=1e-9)


def test_nominal_sensor_reads_within_its_offset_quantisation_and_noise() -> None:
    dm = {"fl": 40.0, "fr": -30.0, "rl": 0.0, "rr": 25.0}
    load = {c: DESIGN[c] + dm[c] for c in CORNERS}
    r = sim.run(at_rest(model="quarter", load_kg=load, duration_s=2.0))
    specs = r.params["ride_height_sensors"]
    offsets = [specs[c.upper()]["offset_mm"] for c in CORNERS]
    assert len(set(offsets)) == 4 and all(abs(o) <= NOMINAL_OFFSET_TOL_MM for o in offsets)
    for c in CORNERS:
        expect_mm = 1000 * dm[c] * G / KS[c]
        read_mm = r.ride_raw[c].astype(float) * 0.05
        spec = specs[c.upper()]
        assert spec["noise_rms_mm"] == 0.1 and spec["bandwidth_hz"] == 20.0
        # 400 samples: the mean is within 4 sigma of noise + half an LSB of the truth+offset
        tol = HALF_LSB_MM + 4 * 0.1 / np.sqrt(read_mm.size)
        assert abs(read_mm.mean() - (expect_mm + spec["offset_mm"])) <= tol
        assert abs(read_mm.mean() - expect_mm) <= NOMINAL_OFFSET_TOL_MM + tol
        assert 0.07 < read_mm.std() < 0.13


def test_softer_spring_sags_more_under_load_and_not_at_design_load() -> None:
    # The plant's spring carries the design load at the design ride height whatever its
    # rate (plant.corner: the preload is the design weight), so a rate tolerance shows as
    # more (or less) sag under a load change, not at the design load.
    soft = replace(FRONT_CORNER, ks_n_per_m=0.95 * FRONT_CORNER.ks_n_per_m)
    spec = RideHeightSpec.ideal()
    r0 = sim.run(at_rest(model="quarter", corners=("fl",), front=soft, ride_height_spec=spec))
    np.testing.assert_allclose(r0.truth["travel_fl_m"], 0.0, atol=1e-9)
    r = sim.run(at_rest(model="quarter", corners=("fl",), front=soft, ride_height_spec=spec,
                        load_kg={"fl": FRONT_CORNER.ms_kg + 50.0}))
    expect = 50.0 * G / (0.95 * FRONT_CORNER.ks_n_per_m)
    np.testing.assert_allclose(r.truth["travel_fl_m"], expect, rtol=1e-6)
    assert expect > 50.0 * G / FRONT_CORNER.ks_n_per_m


def test_travel_follows_the_road_and_matches_the_spring_force() -> None:
    # driving: travel = (spring force - design preload) / Ks, sample by sample
    r = sim.run(Scenario(road_class="C", speed_kph=60.0, duration_s=2.0, seed=2,
                         ride_height_spec=RideHeightSpec.ideal(),
                         load_kg={"fl": 620.0}))
    for c in CORNERS:
        preload = DESIGN[c] * G
        np.testing.assert_allclose(r.truth[f"travel_{c}_m"],
                                   (r.truth[f"spring_force_{c}_n"] - preload) / KS[c],
                                   rtol=1e-9, atol=1e-12)
        err = r.ride_raw[c] * 0.05 - 1000 * r.truth[f"travel_{c}_m"]
        assert np.all(np.abs(err) <= HALF_LSB_MM + 1e-9)
    assert np.ptp(r.truth["travel_fl_m"]) > 0.005


def test_no_sensor_no_frames_and_accelerometers_unchanged() -> None:
    sc = Scenario(road_class="B", speed_kph=50.0, duration_s=1.0, seed=9, sensor="mems")
    with_rh = sim.run(sc)
    without = sim.run(sc.with_(ride_height_sensors=False))
    assert without.ride_raw == {} and without.params["ride_height_sensors"] is None
    assert set(with_rh.ride_raw) == set(CORNERS)
    for c in CORNERS:
        assert with_rh.ride_raw[c].dtype == np.int16
        assert with_rh.ride_raw[c].shape == with_rh.time_s.shape
        assert np.array_equal(with_rh.body_raw[c], without.body_raw[c])
        assert np.array_equal(with_rh.wheel_raw[c], without.wheel_raw[c])
    names = [codec.message_by_id(f.arbitration_id).name for f in frames.iter_frames(without)]
    assert "RIDE_HEIGHT" not in names
    got = [codec.decode(f) for f in frames.iter_frames(with_rh)]
    ride = [d.signals for d in got if d.name == "RIDE_HEIGHT"]
    assert len(ride) == -(-len(with_rh.time_s) // 4)
    for k, s in enumerate(ride):
        assert s["COUNTER"] == k % 16 and s["SENSOR_STATUS"] == 0
        for c in CORNERS:
            assert s[f"RIDE_HEIGHT_{c.upper()}"] == int(with_rh.ride_raw[c][4 * k])


def test_chunked_run_gives_the_same_ride_heights() -> None:
    sc = Scenario(road_class="C", speed_kph=70.0, duration_s=1.5, seed=6)
    whole = sim.run(sc)
    parts = sim.concat(list(sim.iter_chunks(sc, 0.37)))
    for c in CORNERS:
        assert np.array_equal(whole.ride_raw[c], parts.ride_raw[c])
        assert np.array_equal(whole.truth[f"travel_{c}_m"], parts.truth[f"travel_{c}_m"])


# ---- the sensor alone -----------------------------------------------------------------------

def test_ideal_sensor_quantises_to_005_mm_and_saturates_at_12_bits() -> None:
    s = RideHeightSensor(RideHeightSpec.ideal(), 200, np.random.default_rng(0))
    x = np.array([0.0, 0.024, 0.026, -0.074, 1.0, 102.35, 102.4, 150.0, -102.4, -103.0])
    out = s.read(x)
    assert out.dtype == np.int16
    assert out.tolist() == [0, 0, 1, -1, 20, 2047, RAW_MAX, RAW_MAX, RAW_MIN, RAW_MIN]
    assert s.saturation_count == 3  # 102.4 (2048 counts), 150 and -103 mm


def test_offset_and_noise_as_specified() -> None:
    spec = RideHeightSpec(offset_mm=0.8, noise_rms_mm=0.1)
    out = RideHeightSensor(spec, 200, np.random.default_rng(1)).read(np.full(20000, 5.0))
    mm = out * 0.05
    assert mm.mean() == pytest.approx(5.8, abs=0.005)
    # white noise plus the uniform rounding error (LSB^2 / 12)
    assert mm.std() == pytest.approx(np.hypot(0.1, 0.05 / np.sqrt(12)), rel=0.03)


def test_low_pass_bandwidth_and_chunking() -> None:
    spec = RideHeightSpec(bandwidth_hz=20.0)
    t = np.arange(4000) / 200.0

    def gain(f_hz: float) -> float:
        out = RideHeightSensor(spec, 200, np.random.default_rng(0)).read(
            50.0 * np.sin(2 * np.pi * f_hz * t)) * 0.05
        return float(np.ptp(out[2000:])) / 100.0

    assert gain(1.0) == pytest.approx(1.0, abs=0.01)
    assert gain(20.0) == pytest.approx(1 / np.sqrt(2), abs=0.02)  # -3 dB at the corner
    assert gain(60.0) < 0.2  # 2nd order
    nominal = RideHeightSpec.nominal(np.random.default_rng(3))
    x = 20.0 * np.sin(2 * np.pi * 3.0 * t) + 4.0
    one = RideHeightSensor(nominal, 200, np.random.default_rng(5)).read(x)
    chunked = RideHeightSensor(nominal, 200, np.random.default_rng(5))
    parts = [chunked.read(x[a:b]) for a, b in ((0, 7), (7, 1500), (1500, 1500), (1500, 4000))]
    assert np.array_equal(one, np.concatenate(parts))
    # started at rest on its first sample: no transient
    s = RideHeightSensor(RideHeightSpec(bandwidth_hz=20.0), 200, np.random.default_rng(0))
    assert s.read(np.full(10, 30.0)).tolist() == [600] * 10


def test_spec_nominal_ideal_and_validation() -> None:
    a = RideHeightSpec.nominal(np.random.default_rng(11))
    b = RideHeightSpec.nominal(np.random.default_rng(11))
    assert a == b and abs(a.offset_mm) <= NOMINAL_OFFSET_TOL_MM
    assert (a.noise_rms_mm, a.bandwidth_hz, a.filter_order, a.lsb_mm, a.range_mm) == \
        (0.1, 20.0, 2, 0.05, 102.35)
    assert RideHeightSpec.nominal().offset_mm == 0.0
    assert RideHeightSpec.ideal() == RideHeightSpec(0.0, 0.0, None)
    assert RideHeightSpec.ideal().raw_limits == (RAW_MIN, RAW_MAX)
    assert RideHeightSpec(range_mm=50.0).raw_limits == (-1000, 1000)
    for bad in ({"offset_mm": float("nan")}, {"noise_rms_mm": -0.1}, {"bandwidth_hz": 0.0},
                {"lsb_mm": 0.1}, {"range_mm": 200.0}, {"filter_order": 0}):
        with pytest.raises(ValueError):
            RideHeightSpec(**bad)
    with pytest.raises(ValueError, match="rate_hz / 2"):
        RideHeightSensor(RideHeightSpec(bandwidth_hz=150.0), 200, np.random.default_rng(0))
    with pytest.raises(ValueError, match="RideHeightSpec"):
        Scenario(ride_height_spec="ideal")  # type: ignore[arg-type]


def test_batch_workers_return_the_ride_heights() -> None:
    from plant.batch import run_batch

    scs = [Scenario(road_class="C", duration_s=0.5, seed=s) for s in (1, 2)]
    got = run_batch(scs, workers=2)
    for sc, r in zip(scs, got, strict=True):
        want = sim.run(sc)
        assert set(r.ride_raw) == set(CORNERS)
        for c in CORNERS:
            assert np.array_equal(r.ride_raw[c], want.ride_raw[c])
