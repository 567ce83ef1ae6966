"""ecu.core.biquad against scipy.signal.sosfilt (float reference) and, where the PyPI
package installs, against CMSIS-DSP's own arm_biquad_cascade_df1_q31 (bit-exact oracle)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from ecu.core.biquad import BiquadCascadeDf1Q31, BiquadCoeffsQ31
from ecu.core.fixmath import SatCounter
from ecu.filter_design import butter_q31, min_post_shift, q31_to_sos, sos_to_q31

FS_HZ = 200.0
HEADROOM_SHIFT = 14  # Q4.11 counts << 14: 2 bits of headroom below int32 full scale

FILTERS = {
    "lowpass2_5hz": signal.butter(2, 5.0, btype="low", fs=FS_HZ, output="sos"),
    "bandpass4_0p5_20hz": signal.butter(4, [0.5, 20.0], btype="band", fs=FS_HZ, output="sos"),
    "highpass2_0p3hz": signal.butter(2, 0.3, btype="high", fs=FS_HZ, output="sos"),
    "bandpass2_8_15hz": signal.butter(2, [8.0, 15.0], btype="band", fs=FS_HZ, output="sos"),
}


def _q4_11_noise(n: int, seed: int, amp_counts: int = 4096) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.clip(np.rint(rng.normal(0.0, amp_counts, n)), -32768, 32767).astype(np.int64)


def _run(coeffs: BiquadCoeffsQ31, x_counts: np.ndarray, round_output: bool = True) -> np.ndarray:
    f = BiquadCascadeDf1Q31(coeffs, round_output=round_output)
    xs = [int(v) << HEADROOM_SHIFT for v in x_counts]
    return np.array(f.process_block(xs), dtype=np.int64)


@pytest.mark.parametrize("name", sorted(FILTERS))
def test_matches_sosfilt_snr_and_lsb(name: str) -> None:
    sos = FILTERS[name]
    coeffs = sos_to_q31(sos)
    x = _q4_11_noise(4000, seed=11)
    y_q31 = _run(coeffs, x)
    # Reference: the quantised coefficients in float64, in the same Q31 units.
    ref = signal.sosfilt(q31_to_sos(coeffs), x.astype(np.float64) * (1 << HEADROOM_SHIFT))
    err = y_q31 - ref
    snr_db = 10.0 * np.log10(np.sum(ref**2) / np.sum(err**2))
    err_input_lsb = np.max(np.abs(err)) / (1 << HEADROOM_SHIFT)  # in Q4.11 counts
    assert snr_db >= 60.0, f"{name}: SNR {snr_db:.1f} dB"
    assert err_input_lsb <= 0.05, f"{name}: max error {err_input_lsb:.4f} input LSB"
    # And the ideal (unquantised) design: coefficient rounding alone keeps SNR >= 60 dB.
    ideal = signal.sosfilt(sos, x.astype(np.float64) * (1 << HEADROOM_SHIFT))
    snr_ideal_db = 10.0 * np.log10(np.sum(ideal**2) / np.sum((y_q31 - ideal) ** 2))
    assert snr_ideal_db >= 60.0, f"{name}: SNR vs ideal {snr_ideal_db:.1f} dB"


def test_rounding_removes_truncation_bias() -> None:
    # Truncation (CMSIS) biases each stage output by -1/2 LSB, amplified by the feedback DC
    # gain 1/(1 + a1 + a2) (~5600 for a 0.3 Hz high-pass at 200 Hz); rounding has no bias.
    coeffs = sos_to_q31(FILTERS["highpass2_0p3hz"])
    x = _q4_11_noise(3000, seed=8)
    ref = signal.sosfilt(q31_to_sos(coeffs), x.astype(np.float64))
    bias_round = np.mean((_run_raw(coeffs, x, True) - ref)[1000:])
    bias_trunc = np.mean((_run_raw(coeffs, x, False) - ref)[1000:])
    (_b0, _b1, _b2, _a0, a1, a2), = FILTERS["highpass2_0p3hz"]
    expected_trunc = -0.5 / (1.0 + a1 + a2)
    assert abs(bias_trunc - expected_trunc) < 0.2 * abs(expected_trunc)
    assert abs(bias_round) < 0.01 * abs(expected_trunc)


def _run_raw(coeffs: BiquadCoeffsQ31, x: np.ndarray, round_output: bool) -> np.ndarray:
    f = BiquadCascadeDf1Q31(coeffs, round_output=round_output)
    return np.array(f.process_block([int(v) for v in x]), dtype=np.float64)


def test_full_scale_saturates_not_wraps_and_counts() -> None:
    # Low-pass with DC gain 2 (b scaled by 2), constant full-scale input: the exact output
    # 2 * full scale must clip at the rail (a wrap, as in CMSIS, would flip the sign).
    sos = FILTERS["lowpass2_5hz"].copy()
    sos[0, 0:3] *= 2.0
    coeffs = sos_to_q31(sos)
    for x_q31, rail in (((1 << 31) - 1, (1 << 31) - 1), (-(1 << 31), -(1 << 31))):
        sat = SatCounter(limit=1000)
        f = BiquadCascadeDf1Q31(coeffs, sat=sat)
        y = np.array(f.process_block([x_q31] * 400))
        assert sat.count > 0
        assert y[-1] == rail
        assert np.all(np.sign(y[1:]) == np.sign(rail))  # never wraps to the other sign


def test_coefficient_table_validation() -> None:
    ok = (1 << 30, 0, 0, 0, 0)
    with pytest.raises(ValueError, match="post_shift"):
        BiquadCoeffsQ31((ok,), post_shift=8)
    with pytest.raises(ValueError, match="stages"):
        BiquadCoeffsQ31((), post_shift=1)
    with pytest.raises(ValueError, match="5 coefficients"):
        BiquadCoeffsQ31(((1, 2, 3, 4),), post_shift=1)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="int32"):
        BiquadCoeffsQ31(((1 << 31, 0, 0, 0, 0),), post_shift=1)
    # poles on / outside the unit circle: a2 = -1 (pure oscillator), and a1 = 2.5 > 1 + a2
    with pytest.raises(ValueError, match="unit circle"):
        sos_to_q31(np.array([[1.0, 0.0, 0.0, 1.0, 0.0, -1.0]]))
    with pytest.raises(ValueError, match="unit circle"):
        sos_to_q31(np.array([[1.0, 0.0, 0.0, 1.0, -2.5, 1.2]]))
    with pytest.raises(ValueError, match="shape"):
        sos_to_q31(np.zeros((2, 5)))
    with pytest.raises(ValueError):
        BiquadCascadeDf1Q31("not coefficients")  # type: ignore[arg-type]


def test_post_shift_choice_and_design_helper() -> None:
    # Butterworth low-pass: -a1 close to 2 needs post_shift 1 (coefficients up to +-2)
    assert min_post_shift(FILTERS["lowpass2_5hz"]) == 1
    c = butter_q31(2, 5.0, "low", FS_HZ)
    assert c == sos_to_q31(FILTERS["lowpass2_5hz"])
    assert np.allclose(q31_to_sos(c), FILTERS["lowpass2_5hz"], atol=2.0**-29)


def test_reset_and_streaming_equal_block() -> None:
    coeffs = sos_to_q31(FILTERS["bandpass4_0p5_20hz"])
    x = [int(v) << HEADROOM_SHIFT for v in _q4_11_noise(300, seed=3)]
    f = BiquadCascadeDf1Q31(coeffs)
    a = f.process_block(x[:100]) + f.process_block(x[100:])
    f.reset()
    assert f.state_q31 == [0] * 16
    b = f.process_block(x)
    assert a == b




@pytest.mark.parametrize("name", sorted(FILTERS))
def test_bit_exact_against_cmsis_dsp(name: str) -> None:
    dsp = pytest.importorskip("cmsisdsp")
    coeffs = sos_to_q31(FILTERS[name])
    x = _q4_11_noise(2000, seed=5) << HEADROOM_SHIFT
    inst = dsp.arm_biquad_casd_df1_inst_q31()
    flat = np.array([c for st in coeffs.stages_q31 for c in st], dtype=np.int32)
    state = np.zeros(4 * coeffs.num_stages, dtype=np.int32)
    dsp.arm_biquad_cascade_df1_init_q31(inst, coeffs.num_stages, flat, state, coeffs.post_shift)
    y_cmsis = np.asarray(dsp.arm_biquad_cascade_df1_q31(inst, x.astype(np.int32)), dtype=np.int64)
    y_ours = _run_raw(coeffs, x, round_output=False).astype(np.int64)
    assert np.array_equal(y_ours, y_cmsis)
    # Rounding (the project default) differs from truncation by 0 or 1 LSB per stage output;
    # that error passes the stage's feedback 1/A(z) and the later stages: bound by l1 norms.
    y_round = _run_raw(coeffs, x, round_output=True).astype(np.int64)
    sos_q = q31_to_sos(coeffs)
    imp = np.zeros(20000)
    imp[0] = 1.0
    bound = 0.0
    for k in range(len(sos_q)):
        fb = np.array([[1.0, 0.0, 0.0, 1.0, sos_q[k, 4], sos_q[k, 5]]])
        path = np.vstack([fb, sos_q[k + 1 :]])
        bound += np.sum(np.abs(signal.sosfilt(path, imp)))
    diff = np.max(np.abs(y_round - y_cmsis))
    assert 0 < diff <= bound, f"{diff} > {bound:.1f}"
