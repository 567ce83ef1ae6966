"""The ride-height plausibility monitor (ecu.core.ride_monitor) on synthetic travel: the
accelerometers get the analytic second derivative of a multi-sine travel, the ride sensor
the travel itself (quantised, at the RIDE_HEIGHT frame rate), so a sound sensor must pass
and a stuck, inverted, noise-only or wrongly scaled one must fail."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dbc import STANDARD_GRAVITY_MPS2
from ecu.core.dtc import Report
from ecu.core.ride_monitor import UNTESTED, X_PER_RAW_Q8, RideMonitor, RideMonitorParams
from plant.ride_height import RIDE_LSB_MM

FS_HZ = 200
FRAME_TICKS = 4  # RIDE_HEIGHT every 20 ms
COUNTS_PER_G = 2048
# travel: body mode, wheel hop and between (mm, Hz), as a road excites them
TONES = ((4.0, 1.1), (2.0, 1.7), (1.0, 2.9), (0.5, 6.0), (0.3, 11.0))


def _drive(ride_of: object, seconds: float = 40.0, scale: float = 1.0, usable: bool = True,
           lag_ticks: int = 0) -> list[int]:
    """Reports of every corner alike, over `seconds` of the multi-sine travel (amplitudes
    times `scale`); `ride_of(travel_raw, rng)` turns the true travel into the sensor's raw
    values. Returns the non-NOT_COMPLETE reports of corner 0."""
    n = int(seconds * FS_HZ)
    t = np.arange(n) / FS_HZ
    rng = np.random.default_rng(1)
    phase = rng.uniform(0, 2 * math.pi, len(TONES))
    travel_mm = sum(scale * a * np.sin(2 * math.pi * f * t + p)
                    for (a, f), p in zip(TONES, phase, strict=True))
    acc_mps2 = sum(-scale * a * 1e-3 * (2 * math.pi * f) ** 2 * np.sin(2 * math.pi * f * t + p)
                   for (a, f), p in zip(TONES, phase, strict=True))
    a_rel = np.round(acc_mps2 * COUNTS_PER_G / STANDARD_GRAVITY_MPS2).astype(int)
    body = COUNTS_PER_G + rng.integers(-3, 4, n)  # +1 g and a little noise
    wheel = body + a_rel
    ride = ride_of(np.round(travel_mm / RIDE_LSB_MM).astype(int), rng)  # type: ignore[operator]
    ride = np.clip(np.roll(ride, lag_ticks), -2047, 2046)
    mon = RideMonitor()
    out = []
    for k in range(n):
        fresh = k % FRAME_TICKS == 0
        b, w, r = int(body[k]), int(wheel[k]), int(ride[k])
        rep = mon.step((b,) * 4, (w,) * 4, (True,) * 4, (r,) * 4, (fresh,) * 4, (usable,) * 4)
        assert len(set(rep)) == 1  # the four corners got the same input
        if rep[0] != Report.NOT_COMPLETE:
            out.append(rep[0])
    return out


def test_x_per_raw_is_counts_per_g_times_fs_squared_times_the_ride_lsb_over_g() -> None:
    expect = COUNTS_PER_G * FS_HZ ** 2 * RIDE_LSB_MM * 1e-3 / STANDARD_GRAVITY_MPS2
    assert X_PER_RAW_Q8 == round(expect * 256)


@pytest.mark.parametrize("lag_ticks", [0, 4])
def test_a_sound_sensor_passes_every_window(lag_ticks: int) -> None:
    """Also with 20 ms more lag than the frame hold (a slow sensor's filter)."""
    reports = _drive(lambda x, rng: x + rng.integers(-1, 2, len(x)), lag_ticks=lag_ticks)
    windows = (40 * FS_HZ - RideMonitorParams().warmup_ticks) >> RideMonitorParams().window_log2
    assert reports == [Report.PREPASSED] * windows and windows >= 3


def test_a_zero_offset_is_invisible_to_it() -> None:
    """The documented limit: 35 mm of offset (a wrong end-of-line zero) still passes."""
    assert set(_drive(lambda x, rng: x - 700)) == {Report.PREPASSED}


@pytest.mark.parametrize("fault", ["stuck", "inverted", "noise", "double gain", "half gain"])
def test_a_faulty_sensor_fails_every_window(fault: str) -> None:
    faults = {
        "stuck": lambda x, rng: np.full_like(x, 120),
        "inverted": lambda x, rng: -x,
        "noise": lambda x, rng: rng.integers(-100, 101, len(x)),
        "double gain": lambda x, rng: 2 * x,
        "half gain": lambda x, rng: x // 2,
    }
    reports = _drive(faults[fault])
    assert reports and set(reports) == {Report.PREFAILED}


def test_no_verdict_without_travel_or_outside_its_gate() -> None:
    assert _drive(lambda x, rng: x, scale=0.0) == []  # the suspension does not move
    assert _drive(lambda x, rng: np.full_like(x, 120), usable=False) == []  # gate closed


def test_a_corner_without_fresh_ride_values_gets_no_verdict() -> None:
    mon = RideMonitor()
    for k in range(6000):
        a = int(300 * math.sin(2 * math.pi * 1.3 * k / FS_HZ))
        rep = mon.step((2048,) * 4, (2048 + a,) * 4, (True,) * 4, (0,) * 4, (False,) * 4,
                       (True,) * 4)
        assert rep == (Report.NOT_COMPLETE,) * 4
    assert mon.verdict_u8 == [UNTESTED] * 4


@pytest.mark.parametrize("bad", [{"hp_shift": 3}, {"lp_shift": 0}, {"window_log2": 5},
                                 {"rho_min_q8": 0}, {"power_lo_q8": 300},
                                 {"power_hi_q8": 200}, {"x_min_rms_raw": 0}])
def test_impossible_parameters_are_refused(bad: dict[str, int]) -> None:
    with pytest.raises(ValueError, match="ride monitor"):
        RideMonitorParams(**bad)
