"""Debug mode: full-scale and pathological inputs through the filters, the plausibility
monitors, the DTC manager and (when present) the whole EcuCore, checking after every step
that each stored value fits the word its name declares."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from ecu.core.biquad import BiquadCascadeDf1Q31
from ecu.core.debug import DebugCore, check_instance, width_of
from ecu.core.dtc import DtcManager
from ecu.core.fixmath import SatCounter
from ecu.core.plausibility import PlausibilityBank
from ecu.filter_design import sos_to_q31

N = 600


def _patterns() -> dict[str, np.ndarray]:
    """(N, 4) int16 body/wheel count streams."""
    rng = np.random.default_rng(42)
    t = np.arange(N)[:, None] * np.ones((1, 4), dtype=int)
    return {
        "alternating_full_scale": np.where(t % 2 == 0, 32767, -32768),
        "constant_max": np.full((N, 4), 32767),
        "constant_min": np.full((N, 4), -32768),
        "zeros": np.zeros((N, 4), dtype=int),
        "random_bits": rng.integers(-32768, 32768, size=(N, 4)),
        "square_wave_slow": np.where((t // 37) % 2 == 0, 32767, -32768),
    }


def test_width_rules() -> None:
    assert width_of("health_q15") == (16, True)
    assert width_of("h_ema_uq15") == (16, False) and width_of("x_uq31") == (32, False)
    assert width_of("x_uq16") == (32, False) and width_of("x_uq40") == (64, False)
    assert width_of("y1_q31") == (32, True)
    assert width_of("body_q4_11") == (16, True)
    assert width_of("acc_q34_30") == (65, True)
    assert width_of("gain_q16") == (32, True)
    assert width_of("count_u16") == (16, False)
    assert width_of("debounce_s16") == (16, True)
    assert width_of("ms_kg") is None and width_of("x") is None and width_of("rate_hz") is None


def test_checker_catches_an_unsaturated_store() -> None:
    f = BiquadCascadeDf1Q31(sos_to_q31(signal.butter(2, 5.0, fs=200.0, output="sos")))
    check_instance(f)
    f.state_q31[2] = 1 << 31  # what a missing sat_q31 would store
    with pytest.raises(OverflowError, match=r"state_q31\[2\]"):
        check_instance(f, "lp")
    m = DtcManager()
    m.status_u8[3] = 256
    with pytest.raises(OverflowError, match=r"status_u8\[3\]"):
        DebugCore(m)
    bank = PlausibilityBank()
    bank.corners[1].wheel.run_u16 = -1
    with pytest.raises(OverflowError, match=r"corners\[1\]\.wheel\.run_u16"):
        check_instance(bank, "bank")


@pytest.mark.parametrize("name", sorted(_patterns()))
def test_pathological_inputs_keep_every_store_in_range(name: str) -> None:
    x = _patterns()[name]
    sat = SatCounter(limit=1000)
    filters = [
        DebugCore(BiquadCascadeDf1Q31(sos_to_q31(sos), sat=sat))
        for sos in (
            signal.butter(2, 5.0, fs=200.0, output="sos"),
            signal.butter(4, [0.5, 20.0], btype="band", fs=200.0, output="sos"),
            signal.butter(2, 0.3, btype="high", fs=200.0, output="sos"),
        )
    ]
    bank = DebugCore(PlausibilityBank())
    mgr = DebugCore(DtcManager())
    for t in range(N):
        body = tuple(int(v) for v in x[t])
        wheel = tuple(int(v) for v in x[(t * 7) % N])
        for f in filters:
            f.process_q31(body[0] << 16)  # no headroom: full scale must saturate, not wrap
        sens = bank.step(body, wheel, (True, True, t % 3 != 0, t % 50 < 25))
        mgr.step((2, 1, 0, 4), sens, (1, 0, 2, 3))
        if t == N // 2:
            mgr.start_operation_cycle()
    assert mgr.checked > 0 and bank.checked > 0 and filters[0].checked > 0
    if "full_scale" in name or "constant" in name or "square" in name:
        assert sat.count > 0  # full scale through gain >= 1 filters clipped, counted


@pytest.mark.parametrize("name", sorted(_patterns()))
def test_pathological_inputs_through_estimator(name: str) -> None:
    from ecu.calibration_io import load_calibration
    from ecu.core.estimator import DamperEstimator

    x = _patterns()[name]
    est = DebugCore(DamperEstimator(load_calibration()))
    for t in range(N):
        body = tuple(int(v) for v in x[t])
        wheel = tuple(int(v) for v in x[(t * 7) % N])
        est.step(body, wheel, (True, t % 3 != 0, True, t % 50 < 25))
    assert est.checked > 0


@pytest.mark.parametrize("name", sorted(_patterns()))
def test_pathological_inputs_through_ecu_core(name: str) -> None:
    from ecu.calibration_io import load_calibration
    from ecu.core.pipeline import CoreInput, EcuCore

    x = _patterns()[name]
    core = DebugCore(EcuCore(load_calibration()))
    for t in range(N):
        body = tuple(int(v) for v in x[t])
        wheel = tuple(int(v) for v in x[(t * 7) % N])
        ok = (True, t % 3 != 0, True, t % 50 < 25)
        speed = -1 if t < 20 else (t * 97) % 65536
        out = core.step(CoreInput(t, body, wheel, ok, speed))
        assert all(0 <= s <= 0xFF for s in out.dtc_status)
        for cs in out.corners:
            assert 0 <= cs.state <= 15 and 0 <= cs.health_q15 <= 0xFFFF
            assert 0 <= cs.confidence_halfpct <= 255 and 0 <= cs.saturation_count <= 255
            assert 0 <= cs.vrel_rms_q6_mmps <= 0xFFFF
        if t == N // 2:
            core.start_operation_cycle()
    assert core.checked > 0
    assert all(isinstance(v, int) for v in core.dtc_snapshot())


def test_a_campaign_drive_through_the_debug_core() -> None:
    """30 s of campaign run full-099 (class B, ride heights) through the debug EcuCore: the
    first estimates read above 1.0 (h_ema_uq15 > 32767, an unsigned Q1.15 word), past the
    solves, load estimates and verdicts; every stored value fits its declared word."""
    from ecu.calibration_io import load_calibration
    from ecu.core.pipeline import CoreInput, EcuCore
    from tests.estimator_drive import campaign_inputs

    x = campaign_inputs("full-099", 30.0)
    assert x[:, 16:20].any()  # with its ride heights
    rows = x.tolist()
    core = DebugCore(EcuCore(load_calibration()))
    peak = 0
    for k, r in enumerate(rows):
        core.step(CoreInput(k, tuple(r[0:4]), tuple(r[4:8]), (True,) * 4, -1,
                            tuple(r[12:16]), tuple(bool(v) for v in r[16:20])))
        peak = max(peak, *core.estimator.h_ema_uq15)
    assert peak > 32767 and min(core.estimator.n_est) > 10
