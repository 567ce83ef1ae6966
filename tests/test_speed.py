"""Speed profiles: exact distance, ramps, stop-and-go cycles, the text syntax."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.integrate

from plant.speed import SpeedProfile, constant, parse_speed_profile, ramp, stop_and_go


def test_constant_distance_is_v_times_t() -> None:
    profile = constant(72.0)  # 20 m/s
    t = np.array([0.0, 0.5, 10.0, 3600.0])
    np.testing.assert_allclose(profile.speed_mps(t), 20.0)
    np.testing.assert_allclose(profile.distance_m(t), 20.0 * t, rtol=1e-12)
    assert profile.speed_kph(1.0) == pytest.approx(72.0)


def test_ramp_distance_analytic_then_hold() -> None:
    profile = ramp(36.0, 108.0, 100.0)  # 10 -> 30 m/s, a = 0.2 m/s^2
    t = np.array([0.0, 25.0, 100.0, 160.0])
    np.testing.assert_allclose(profile.speed_mps(t), [10.0, 15.0, 30.0, 30.0])
    expected = np.array([0.0, 10 * 25 + 0.1 * 25**2, 10 * 100 + 0.1 * 100**2,
                         2000.0 + 30.0 * 60.0])
    np.testing.assert_allclose(profile.distance_m(t), expected, rtol=1e-12)
    down = ramp(100.0, 0.0, 20.0)
    assert down.distance_m(1e4) == pytest.approx(0.5 * 100 / 3.6 * 20.0)


def test_stop_and_go_cycles() -> None:
    profile = stop_and_go(cruise_kph=54.0, period_s=60.0, stop_s=10.0, accel_mps2=1.5)
    t = np.arange(0.0, 300.0, 0.01)
    v = profile.speed_mps(t)
    assert np.all(v >= 0.0)
    assert v.max() == pytest.approx(15.0)
    # Standstill of 10 s at the start of each 60 s cycle, then 10 s accelerating at 1.5 m/s^2.
    for k in range(5):
        cycle = (t >= 60.0 * k) & (t < 60.0 * k + 10.0)
        assert np.all(v[cycle] == 0.0)
    assert profile.speed_mps(60.0 * 2 + 10.0 + 4.0) == pytest.approx(6.0)
    accel = np.diff(v) / 0.01
    assert np.max(np.abs(accel)) <= 1.5 + 1e-6
    # Distance per cycle: cruise 30 s at 15 m/s plus two 10 s ramps of mean 7.5 m/s.
    per_cycle_m = 15.0 * 30.0 + 2 * 7.5 * 10.0
    assert profile.distance_m(300.0) == pytest.approx(5 * per_cycle_m, rel=1e-12)
    # Distance is the integral of speed (independent numerical quadrature).
    numeric = scipy.integrate.cumulative_trapezoid(v, t, initial=0.0)
    np.testing.assert_allclose(profile.distance_m(t), numeric, atol=1e-3)
    assert np.all(np.diff(profile.distance_m(t)) >= 0.0)


def test_stop_and_go_rejects_impossible_cycle() -> None:
    with pytest.raises(ValueError, match="too short"):
        stop_and_go(100.0, 20.0, 10.0, 1.0)
    with pytest.raises(ValueError, match="accel_mps2"):
        stop_and_go(50.0, 60.0, 10.0, 0.0)


@pytest.mark.parametrize(
    ("text", "speed_at_t"),
    [
        ("80", {0.0: 80.0, 1e4: 80.0}),
        (" const:50 ", {3.0: 50.0}),
        ("ramp:30:130:300", {0.0: 30.0, 150.0: 80.0, 900.0: 130.0}),
        ("stopgo:40:60:10", {5.0: 0.0, 30.0: 40.0, 65.0: 0.0}),
        ("stopgo:36:60:10:2", {15.0: 36.0, 12.5: 18.0}),
    ],
)
def test_parse_speed_profile(text: str, speed_at_t: dict[float, float]) -> None:
    profile = parse_speed_profile(text)
    for t_s, kph in speed_at_t.items():
        assert profile.speed_kph(t_s) == pytest.approx(kph, abs=1e-9)
    assert parse_speed_profile(profile.label) == profile


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("", "empty speed profile"),
        ("-10", "between 0 and 400"),
        ("fast", "bad speed profile 'fast'"),
        ("ramp:30:130", "bad speed profile 'ramp:30:130'"),
        ("ramp:30:abc:10", "must be numbers"),
        ("ramp:30:-5:10", "ramp end speed"),
        ("ramp:30:50:0", "duration_s must be positive"),
        ("stopgo:40:10:10", "too short"),
        ("nan", "between 0 and 400"),
    ],
)
def test_parse_errors_name_the_problem(text: str, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        parse_speed_profile(text)


def test_negative_speed_and_time_rejected() -> None:
    with pytest.raises(ValueError, match="between 0 and"):
        constant(-1.0)
    with pytest.raises(ValueError, match=">= 0 m/s"):
        SpeedProfile((0.0, 1.0), (1.0, -1.0))
    with pytest.raises(ValueError, match="t_s must be finite and >= 0"):
        constant(50.0).distance_m(np.array([-1.0]))
