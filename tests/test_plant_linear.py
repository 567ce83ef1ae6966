"""The linear quarter car against its analytic 2-DOF transfer functions and eigenvalues."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from plant.params import CornerParams
from plant.scenario import Scenario
from plant.sim import run

# Thesis Table 3.1, typed in again here.
MS, MUS, KS, KT, CT = 566.0, 54.0, 28_000.0, 160_000.0, 100.0
CS = 1500.0
FS = 200.0


def analytic_accel_per_road(f_hz: np.ndarray, cs: float = CS, ct: float = CT):
    """Body and wheel acceleration per road elevation of the linear 2-DOF quarter car."""
    w = 2 * np.pi * f_hz
    s = 1j * w
    hs, hu = [], []
    for si in s:
        a = np.array([[MS * si**2 + cs * si + KS, -(cs * si + KS)],
                      [-(cs * si + KS), MUS * si**2 + (cs + ct) * si + KS + KT]])
        zs, zu = np.linalg.solve(a, np.array([0.0, KT + ct * si]))
        hs.append(si**2 * zs)
        hu.append(si**2 * zu)
    return np.array(hs), np.array(hu)


def linear_scenario(**kw) -> Scenario:
    base = dict(road_class="B", speed_kph=60.0, duration_s=240.0, seed=11, model="quarter",
                corners=("fl",), damper_linear_ns_per_m=CS, bumpstop=False, sensor="ideal",
                friction_n=0.0, topmount=False)
    base.update(kw)
    return Scenario(**base)


def test_body_and_wheel_transfer_functions_match_analytic() -> None:
    r = run(linear_scenario())
    x = r.truth["road_fl_m"]
    f, pxx = scipy.signal.welch(x, fs=FS, nperseg=2048)
    hs_a, hu_a = analytic_accel_per_road(f)
    band = (f >= 0.5) & (f <= 15.0)
    for y, h_a in ((r.body_mps2["fl"], hs_a), (r.wheel_mps2["fl"], hu_a)):
        _, pxy = scipy.signal.csd(x, y, fs=FS, nperseg=2048)
        h1 = pxy / pxx  # H1 estimator
        err = np.abs(np.abs(h1[band]) - np.abs(h_a[band])) / np.abs(h_a[band])
        assert np.median(err) < 0.05


def test_transfer_function_changes_with_damping() -> None:
    """The comparison above can fail: the same data do not match a different damper."""
    r = run(linear_scenario(duration_s=120.0))
    x = r.truth["road_fl_m"]
    f, pxx = scipy.signal.welch(x, fs=FS, nperseg=2048)
    _, pxy = scipy.signal.csd(x, r.body_mps2["fl"], fs=FS, nperseg=2048)
    band = (f >= 0.5) & (f <= 15.0)
    hs_wrong, _ = analytic_accel_per_road(f, cs=3000.0)
    err = np.abs(np.abs(pxy / pxx)[band] - np.abs(hs_wrong[band])) / np.abs(hs_wrong[band])
    assert np.median(err) > 0.10


def test_undamped_natural_frequencies() -> None:
    m = np.diag([MS, MUS])
    k = np.array([[KS, -KS], [-KS, KS + KT]])
    f_hz = np.sqrt(scipy.linalg.eigh(k, m, eigvals_only=True)) / (2 * np.pi)
    assert f_hz[0] == pytest.approx(1.03, abs=0.01)
    assert f_hz[1] == pytest.approx(9.40, abs=0.01)
    # The simulated free vibration of the (almost) undamped corner rings at those modes.
    corner = CornerParams(ms_kg=MS, mus_kg=MUS, ks_n_per_m=KS, kt_n_per_m=KT, ct_ns_per_m=0.0)
    r = run(linear_scenario(road_class="flat", duration_s=100.0, front=corner,
                            damper_linear_ns_per_m=1e-3, initial_body_offset_m=0.01))
    for signal, mode in ((r.truth["zs_fl_m"], 0), (r.truth["wheel_accel_fl_mps2"], 1)):
        spec = np.abs(np.fft.rfft((signal - signal.mean()) * np.hanning(signal.size)))
        freqs = np.fft.rfftfreq(signal.size, 1 / FS)
        near = np.abs(freqs - f_hz[mode]) < 2.0
        peak = freqs[near][np.argmax(spec[near])]
        assert peak == pytest.approx(f_hz[mode], abs=0.02)
