"""ecu.core.plausibility monitors on synthetic int16 streams, alone and feeding the DTC
manager: each sensor fault sets its own DTC and never a service-damper DTC."""

from __future__ import annotations

import numpy as np
import pytest

from ecu.core import dtc as d
from ecu.core.dtc import TF, DtcKind, DtcManager, Report
from ecu.core.plausibility import PlausibilityBank, PlausibilityParams

NC, PP, PF, P, F = (int(r) for r in Report)
LOST, E2E, B_STUCK, B_SAT, B_LVL, W_STUCK, W_SAT, W_LVL = range(8)


def _noise(rng: np.random.Generator, n: int, mean: int = 2048, sd: float = 60.0) -> np.ndarray:
    return np.clip(np.rint(rng.normal(mean, sd, size=(n, 4))), -32768, 32767).astype(int)


def _run(bank: PlausibilityBank, body: np.ndarray, wheel: np.ndarray, ok: np.ndarray) -> list:
    return [
        bank.step(tuple(int(v) for v in body[t]), tuple(int(v) for v in wheel[t]),
                  tuple(bool(v) for v in ok[t]))
        for t in range(len(body))
    ]


def test_healthy_vehicle_passes_everything() -> None:
    rng = np.random.default_rng(1)
    n = 2100
    out = _run(PlausibilityBank(), _noise(rng, n), _noise(rng, n), np.ones((n, 4), bool))
    for c in range(4):
        res = np.array([o[c] for o in out])
        assert not np.any(res == PF)
        assert np.all(res[:, LOST] == PP)
        assert np.sum(res[:, E2E] == PP) == n // 200  # one verdict per 200-tick window
        assert np.sum(res[:, B_LVL] == PP) == 1  # the 2048-sample level window completed once


def test_signal_lost_after_lost_ticks() -> None:
    rng = np.random.default_rng(2)
    n = 60
    ok = np.ones((n, 4), bool)
    ok[10:, 1] = False  # FR frames stop at tick 10
    out = _run(PlausibilityBank(PlausibilityParams(lost_ticks=20)), _noise(rng, n),
               _noise(rng, n), ok)
    lost = [o[1][LOST] for o in out]
    assert lost[:10] == [PP] * 10
    assert lost[10:29] == [NC] * 19  # a short gap is not yet a verdict
    assert lost[29:] == [PF] * (n - 29)  # the 20th missing tick prefails
    assert all(o[1][B_STUCK] == NC for o in out[10:])  # no data, no channel verdicts


def test_e2e_rate_window() -> None:
    rng = np.random.default_rng(3)
    n = 600
    ok = np.ones((n, 4), bool)
    ok[200:400:5, 0] = False  # 40 of 200 invalid in the second window (20 %)
    ok[400:600:20, 0] = False  # 10 of 200 in the third (5 %)
    ok[:200, 2] = False  # RL: all invalid: signal lost, not an E2E rate
    out = _run(PlausibilityBank(PlausibilityParams(e2e_window_ticks=200, e2e_max_invalid=20)),
               _noise(rng, n), _noise(rng, n), ok)
    verdicts = [o[0][E2E] for o in out if o[0][E2E] != NC]
    assert verdicts == [PP, PF, PP]
    assert [o[2][E2E] for o in out if o[2][E2E] != NC] == [PP, PP]


def test_stuck_needs_other_sensors_moving() -> None:
    rng = np.random.default_rng(4)
    n = 300
    body, wheel = _noise(rng, n), _noise(rng, n)
    body[50:, 3] = 1234  # RR body sensor freezes
    out = _run(PlausibilityBank(PlausibilityParams(stuck_ticks=100)), body, wheel,
               np.ones((n, 4), bool))
    res = [o[3][B_STUCK] for o in out]
    first_pf = res.index(PF)
    assert first_pf == 149  # 100 equal samples: ticks 50..149
    assert all(r == PF for r in res[first_pf:])
    # a vehicle at rest with ideal sensors: everything constant -> no verdict, not a fault
    const = np.full((n, 4), 2048)
    out2 = _run(PlausibilityBank(PlausibilityParams(stuck_ticks=100)), const, const,
                np.ones((n, 4), bool))
    assert {o[c][k] for o in out2[120:] for c in range(4) for k in (B_STUCK, W_STUCK)} == {NC}


def test_saturation_at_full_scale() -> None:
    bank = PlausibilityBank()
    res = bank.step((32767, -32768, 32766, 0), (-32767, 0, 0, 0), (True,) * 4)
    assert [r[B_SAT] for r in res] == [PF, PF, PP, PP]
    assert [r[W_SAT] for r in res] == [PF, PP, PP, PP]


@pytest.mark.parametrize("mean, expect", [(2048, PP), (2048 + 500, PP), (0, PF), (-2048, PF),
                                          (2048 + 600, PF)])
def test_static_level_window(mean: int, expect: int) -> None:
    rng = np.random.default_rng(5)
    n = 1 << 11
    body = _noise(rng, n, mean=mean, sd=300.0)
    out = _run(PlausibilityBank(PlausibilityParams(level_window_log2=11, level_tol_q4_11=512)),
               body, _noise(rng, n), np.ones((n, 4), bool))
    assert all(o[0][B_LVL] == NC for o in out[:-1])
    assert out[-1][0][B_LVL] == expect
    assert out[-1][0][W_LVL] == PP


def _clipped_wheel(n: int, amp: float, rng: np.random.Generator) -> np.ndarray:
    """A +-8 g wheel sensor (clips at +-16384 counts) on a road that drives it past its range:
    a 9.3 Hz swing of `amp` counts around +1 g, flat at the rails like a real clipped part."""
    t = np.arange(n) / 200.0
    x = 2048 + amp * np.sin(2 * np.pi * 9.3 * t) + rng.normal(0.0, 30.0, n)
    return np.clip(np.rint(x), -16384, 16384).astype(int)


def test_level_window_with_clipped_samples_is_not_judged() -> None:
    # A healthy sensor whose true mean is +1 g, clipped more on its top rail than on its
    # bottom one: the clipped mean is well off +1 g, yet nothing is wrong with the part.
    rng = np.random.default_rng(8)
    n = 1 << 11
    wheel = _noise(rng, n)
    wheel[:, 1] = _clipped_wheel(n, 20000.0, rng)
    assert abs(wheel[:, 1].mean() - 2048) > 512  # the old rule would prefail this window
    out = _run(PlausibilityBank(), _noise(rng, n), wheel, np.ones((n, 4), bool))
    assert out[-1][1][W_LVL] == NC
    assert out[-1][0][W_LVL] == PP
    assert not any(o[1][W_STUCK] == PF or o[1][W_SAT] == PF for o in out)


def test_level_window_with_a_few_clips_is_still_judged() -> None:
    # 2**-6 of the window (32 samples) may be clipped; an implausible level with a short
    # clipped burst (a pothole) still prefails.
    rng = np.random.default_rng(9)
    n = 1 << 11
    wheel = _noise(rng, n, mean=-2048)  # inverted sensor: -1 g at rest
    wheel[100:130, 2] = 16384  # 30 samples at the rail: 29 flat repeats
    out = _run(PlausibilityBank(), _noise(rng, n), wheel, np.ones((n, 4), bool))
    assert out[-1][2][W_LVL] == PF
    wheel[100:140, 2] = 16384  # 39 repeats: too many to judge the window
    out = _run(PlausibilityBank(), _noise(rng, n), wheel, np.ones((n, 4), bool))
    assert out[-1][2][W_LVL] == NC


def test_params_validation() -> None:
    with pytest.raises(ValueError):
        PlausibilityParams(lost_ticks=0)
    with pytest.raises(ValueError):
        PlausibilityParams(e2e_max_invalid=200, e2e_window_ticks=200)
    with pytest.raises(ValueError):
        PlausibilityParams(level_window_log2=20)
    with pytest.raises(ValueError):
        PlausibilityParams(level_window_log2=8, level_max_clipped_log2=9)
    with pytest.raises(ValueError):
        PlausibilityParams(clip_min_q4_11=0)


@pytest.mark.parametrize("fault", ["lost", "stuck", "saturated", "inverted"])
def test_sensor_fault_sets_sensor_dtc_never_service_damper(fault: str) -> None:
    """Monitors -> DTC manager, with the damper monitor claiming "worn" on every tick."""
    rng = np.random.default_rng(6)
    n = 4200
    body, wheel = _noise(rng, n), _noise(rng, n, sd=400.0)
    ok = np.ones((n, 4), bool)
    c = 1
    if fault == "lost":
        ok[:, c] = False
    elif fault == "stuck":
        wheel[:, c] = 777
    elif fault == "saturated":
        wheel[:, c] = 32767
    else:
        body[:, c] = -body[:, c]  # mounted upside down: reads -1 g
    bank, mgr = PlausibilityBank(), DtcManager()
    for t in range(n):
        sens = bank.step(tuple(int(v) for v in body[t]), tuple(int(v) for v in wheel[t]),
                         tuple(bool(v) for v in ok[t]))
        mgr.step((PF,) * 4, sens, (PP,) * 4)
    expected_kind = {
        "lost": DtcKind.FRAME_LOST,
        "stuck": DtcKind.WHEEL_STUCK,
        "saturated": DtcKind.WHEEL_SATURATED,
        "inverted": DtcKind.BODY_LEVEL,
    }[fault]
    assert mgr.status_of(expected_kind, c) & TF
    assert mgr.status_of(DtcKind.DAMPER, c) == d.STATUS_CLEARED  # never a service damper
    # the healthy corners' damper tests did run (and failed, as the fake monitor said)
    assert all(mgr.status_of(DtcKind.DAMPER, k) & TF for k in (0, 2, 3))
