"""MEMS accelerometer model: counts at rest, noise density, anti-alias filter, clipping,
quantisation, seamless chunking."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.signal

from plant.sensor import MEMS_BIAS_TOL_MPS2, MEMS_SCALE_TOL, Accelerometer, AccelSpec

G_MPS2 = 9.80665  # standard gravity (CGPM 1901)
LSB_MPS2 = G_MPS2 / 2048.0  # 1/2048 g, the DBC factor
OUT_HZ = 200
IN_HZ = 2000


def _quiet_mems() -> AccelSpec:
    """The MEMS signal chain (ADC, filter, decimation) without noise, bias or scale error."""
    return dataclasses.replace(AccelSpec.mems(), noise_density_ug_per_rthz=0.0,
                               bias_mps2=0.0, scale_error=0.0)


def _tone_amplitude(y: np.ndarray, f_hz: float, fs_hz: float) -> float:
    """Least-squares amplitude of a sinusoid at f_hz in y (with a constant term)."""
    t = np.arange(y.size) / fs_hz
    basis = np.column_stack([np.cos(2 * np.pi * f_hz * t), np.sin(2 * np.pi * f_hz * t),
                             np.ones_like(t)])
    coef, *_ = np.linalg.lstsq(basis, y, rcond=None)
    return float(math.hypot(coef[0], coef[1]))


def test_ideal_at_rest_reads_one_g_exactly() -> None:
    sensor = Accelerometer(AccelSpec.ideal(), OUT_HZ, np.random.default_rng(0))
    raw = sensor.read(np.full(IN_HZ, G_MPS2), IN_HZ)
    assert raw.dtype == np.int16
    assert raw.size == OUT_HZ
    assert np.all(raw == round(G_MPS2 / LSB_MPS2)) and raw[0] == 2048
    assert sensor.clip_count == 0


def test_ideal_is_exact_point_sampling_with_lsb_quantisation() -> None:
    rng = np.random.default_rng(4)
    f = rng.uniform(-15.0, 15.0, 4000) * G_MPS2
    sensor = Accelerometer(AccelSpec.ideal(), OUT_HZ, np.random.default_rng(0))
    raw = sensor.read(f, IN_HZ)
    np.testing.assert_array_equal(raw, np.round(f[::10] / LSB_MPS2).astype(np.int16))
    assert np.max(np.abs(raw * LSB_MPS2 - f[::10])) <= 0.5 * LSB_MPS2 + 1e-12


def test_quantisation_step_is_one_2048th_g() -> None:
    # A slow ramp over 0.02 g: every count from start to end appears, in steps of 1.
    f = np.linspace(1.0, 1.02, 20000) * G_MPS2
    raw = Accelerometer(AccelSpec.ideal(), OUT_HZ, np.random.default_rng(0)).read(f, IN_HZ)
    steps = np.unique(np.diff(raw.astype(int)))
    assert set(steps) == {0, 1}
    assert int(raw[-1]) - int(raw[0]) == pytest.approx(0.02 * 2048, abs=1)


def test_clipping_at_16_g_is_counted() -> None:
    f = np.full(IN_HZ, G_MPS2)
    f[100:600] = 20.0 * G_MPS2  # output samples 10..59
    f[1000:1300] = -20.0 * G_MPS2  # output samples 100..129
    sensor = Accelerometer(AccelSpec.ideal(), OUT_HZ, np.random.default_rng(0))
    raw = sensor.read(f, IN_HZ)
    assert np.all(raw[10:60] == 32767) and np.all(raw[100:130] == -32768)
    assert sensor.clip_count == 80
    assert raw[9] == 2048 and raw[60] == 2048  # no wrap-around past the rail
    mems = Accelerometer(_quiet_mems(), OUT_HZ, np.random.default_rng(0))
    raw_mems = mems.read(f, IN_HZ)
    # 400 internal 1 kHz samples above 16 g, give or take one per edge (sinc^2 ADC smear)
    assert mems.adc_clip_count == pytest.approx(400, abs=4)
    assert raw_mems.max() == 32767 and raw_mems.min() == -32768 and mems.clip_count > 0


def test_mems_at_rest_mean_within_bias_spec_and_noise_matches_density() -> None:
    spec = AccelSpec.mems(np.random.default_rng(7))  # this part's bias and scale error
    assert abs(spec.bias_mps2) <= MEMS_BIAS_TOL_MPS2 and abs(spec.scale_error) <= MEMS_SCALE_TOL
    sensor = Accelerometer(spec, OUT_HZ, np.random.default_rng(8))
    duration_s = 60
    raw = sensor.read(np.full(IN_HZ * duration_s, G_MPS2), IN_HZ)
    y = raw * LSB_MPS2
    assert abs(y.mean() - G_MPS2) <= MEMS_BIAS_TOL_MPS2 + MEMS_SCALE_TOL * G_MPS2
    assert y.mean() == pytest.approx(G_MPS2 * (1 + spec.scale_error) + spec.bias_mps2,
                                     abs=0.5 * LSB_MPS2)
    # Analog Butterworth noise bandwidth: fc * (pi / 2N) / sin(pi / 2N); plus LSB^2 / 12.
    order, fc_hz = spec.antialias_order, spec.antialias_cutoff_hz
    assert fc_hz is not None
    enbw_hz = fc_hz * (math.pi / (2 * order)) / math.sin(math.pi / (2 * order))
    density_mps2 = spec.noise_density_ug_per_rthz * 1e-6 * G_MPS2
    expected_std = math.sqrt(density_mps2**2 * enbw_hz + LSB_MPS2**2 / 12)
    assert y.std() == pytest.approx(expected_std, rel=0.15)
    # In-band density after decimation is the data-sheet density.
    f, psd = scipy.signal.welch(y, fs=OUT_HZ, nperseg=1024)
    band = (f > 2.0) & (f < 20.0)
    assert math.sqrt(np.mean(psd[band])) == pytest.approx(density_mps2, rel=0.15)


def test_fixed_mems_spec_values() -> None:
    a, b = AccelSpec.mems(), AccelSpec.mems()
    assert a == b and a.bias_mps2 != 0.0 and a.noise_density_ug_per_rthz > 0
    drawn = {AccelSpec.mems(np.random.default_rng(s)).bias_mps2 for s in range(5)}
    assert len(drawn) == 5


def test_trimmed_mems_part_has_no_scale_error_and_the_same_bias() -> None:
    for seed in range(5):
        part = AccelSpec.mems(np.random.default_rng(seed))
        trimmed = AccelSpec.mems(np.random.default_rng(seed), scale_trimmed=True)
        assert part.scale_error != 0.0 and trimmed.scale_error == 0.0
        assert trimmed == dataclasses.replace(part, scale_error=0.0)
    # At rest the trimmed part reads exactly g + its bias; the untrimmed one g (1 + e) + bias.
    spec = dataclasses.replace(AccelSpec.mems(np.random.default_rng(3), scale_trimmed=True),
                               noise_density_ug_per_rthz=0.0)
    raw = Accelerometer(spec, OUT_HZ, np.random.default_rng(0)).read(
        np.full(2 * IN_HZ, G_MPS2), IN_HZ)
    expected_counts = (G_MPS2 + spec.bias_mps2) / G_MPS2 * 2048
    assert np.abs(raw[OUT_HZ:] - expected_counts).max() <= 1.0


def test_trimmed_sensor_scenario_changes_only_the_scale_errors() -> None:
    from plant.scenario import Scenario
    from plant.sim import Simulator

    specs = {kind: Simulator(Scenario(seed=11, duration_s=1.0, sensor=kind)).sensor_specs
             for kind in ("mems", "mems-trimmed")}
    assert specs["mems"].keys() == specs["mems-trimmed"].keys()
    for name, part in specs["mems"].items():
        assert part["scale_error"] != 0.0
        assert specs["mems-trimmed"][name] == {**part, "scale_error": 0.0}
    with pytest.raises(ValueError, match="mems-trimmed"):
        Scenario(sensor="mems-trimed")


@pytest.mark.parametrize("tone_hz", [105.0, 150.0, 330.0, 990.0])
def test_antialias_attenuates_above_output_nyquist(tone_hz: float) -> None:
    amp_mps2 = 4.0 * G_MPS2
    t = np.arange(3 * IN_HZ) / IN_HZ
    f = G_MPS2 + amp_mps2 * np.sin(2 * np.pi * tone_hz * t)
    raw = Accelerometer(_quiet_mems(), OUT_HZ, np.random.default_rng(0)).read(f, IN_HZ)
    alias_hz = abs(tone_hz - OUT_HZ * round(tone_hz / OUT_HZ))
    y = raw[OUT_HZ // 2:] * LSB_MPS2  # skip 0.5 s of filter settling
    # The residual is at most a few counts, so bound it by the quantisation floor as well.
    residual = _tone_amplitude(y, alias_hz, OUT_HZ) if alias_hz > 0 else abs(
        y.mean() - G_MPS2)
    assert 20 * math.log10(max(residual, 1e-12) / amp_mps2) <= -40.0


def test_antialias_passes_10_hz_within_half_db() -> None:
    amp_mps2 = 4.0 * G_MPS2
    t = np.arange(3 * IN_HZ) / IN_HZ
    f = G_MPS2 + amp_mps2 * np.sin(2 * np.pi * 10.0 * t)
    raw = Accelerometer(_quiet_mems(), OUT_HZ, np.random.default_rng(0)).read(f, IN_HZ)
    gain_db = 20 * math.log10(_tone_amplitude(raw[OUT_HZ // 2:] * LSB_MPS2, 10.0, OUT_HZ)
                              / amp_mps2)
    assert abs(gain_db) <= 0.5


def test_no_startup_transient() -> None:
    raw = Accelerometer(_quiet_mems(), OUT_HZ, np.random.default_rng(0)).read(
        np.full(IN_HZ, 0.3 * G_MPS2), IN_HZ)
    assert np.all(raw == round(0.3 * 2048))


def test_chunked_reads_equal_one_shot() -> None:
    rng = np.random.default_rng(3)
    n = 7 * IN_HZ
    f = G_MPS2 + 3.0 * G_MPS2 * np.sin(2 * np.pi * 1.3 * np.arange(n) / IN_HZ)
    f += rng.normal(0.0, 2.0, n)
    f[5000:5200] = 18.0 * G_MPS2  # clipping inside a chunk boundary region
    spec = AccelSpec.mems(np.random.default_rng(1))
    for make_spec in (spec, AccelSpec.ideal()):
        whole = Accelerometer(make_spec, OUT_HZ, np.random.default_rng(99))
        expected = whole.read(f, IN_HZ)
        parts = Accelerometer(make_spec, OUT_HZ, np.random.default_rng(99))
        cuts = np.unique(np.concatenate((rng.integers(1, n, 40), [5003, 5004, 5105, 5199])))
        pieces = [parts.read(chunk, IN_HZ) for chunk in np.split(f, cuts)]
        pieces.append(parts.read(np.zeros(0), IN_HZ))
        np.testing.assert_array_equal(np.concatenate(pieces), expected)
        assert expected.size == n // 10
        assert (parts.clip_count, parts.adc_clip_count) == (whole.clip_count,
                                                             whole.adc_clip_count)


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: Accelerometer(AccelSpec.mems(), 300, np.random.default_rng(0)),
         "integer multiple of output_rate_hz"),
        (lambda: Accelerometer(AccelSpec.mems(), OUT_HZ, np.random.default_rng(0)).read(
            np.zeros(10), 1500), "integer multiple of internal_rate_hz=1000"),
        (lambda: Accelerometer(AccelSpec.ideal(), OUT_HZ, np.random.default_rng(0)).read(
            np.zeros(10), 250), "integer multiple of output_rate_hz=200"),
        (lambda: dataclasses.replace(AccelSpec.mems(), range_g=32.0), "range_g"),
        (lambda: dataclasses.replace(AccelSpec.mems(), antialias_cutoff_hz=600.0),
         "antialias_cutoff_hz"),
        (lambda: dataclasses.replace(AccelSpec.mems(), noise_density_ug_per_rthz=-1.0),
         "noise_density"),
        (lambda: Accelerometer(AccelSpec.ideal(), OUT_HZ, np.random.default_rng(0)).read(
            np.array([np.nan]), IN_HZ), "finite"),
    ],
)
def test_bad_arguments_raise_value_error(make: object, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        make()  # type: ignore[operator]


def test_input_rate_may_not_change_mid_stream() -> None:
    sensor = Accelerometer(AccelSpec.mems(), OUT_HZ, np.random.default_rng(0))
    sensor.read(np.full(100, G_MPS2), IN_HZ)
    with pytest.raises(ValueError, match="changed"):
        sensor.read(np.full(100, G_MPS2), 1000)


def test_mems_chain_matches_scipy_reference() -> None:
    # Second implementation of the documented chain with scipy only: sinc^2 FIR at the input
    # rate, keep every 2nd sample (end of each 1 kHz period), 6th-order 40 Hz Butterworth
    # at 1 kHz, keep every 5th, round to 1/2048 g.
    rng = np.random.default_rng(12)
    f = G_MPS2 + np.cumsum(rng.normal(0.0, 0.3, 4 * IN_HZ))
    taps = np.convolve([0.5, 0.5], [0.5, 0.5])
    adc = scipy.signal.lfilter(taps, 1.0, f, zi=scipy.signal.lfilter_zi(taps, 1.0) * f[0])[0]
    internal = adc[1::2]
    sos = scipy.signal.butter(6, 40.0, fs=1000, output="sos")
    lp = scipy.signal.sosfilt(sos, internal, zi=scipy.signal.sosfilt_zi(sos) * internal[0])[0]
    expected = np.round(lp[::5] / LSB_MPS2)
    raw = Accelerometer(_quiet_mems(), OUT_HZ, np.random.default_rng(0)).read(f, IN_HZ)
    assert np.max(np.abs(raw - expected)) <= 1  # float summation order may flip a rounding
    assert np.mean(raw == expected) > 0.99
