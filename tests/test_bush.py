"""The top-mount bush lead-lag of the damper regressors (ecu.calibration_design.bush_q30)."""

from __future__ import annotations

import dataclasses

import numpy as np

from ecu.calibration_design import VehicleData, bush_q30, linear_slope_ns_per_m


def _series_impedance(f_hz: np.ndarray, c_ns_per_m: float, k_n_per_m: float,
                      cb_ns_per_m: float) -> np.ndarray:
    """Force per velocity of a linear damper c in series with a bush (k parallel cb)."""
    s = 2j * np.pi * f_hz
    z_bush = cb_ns_per_m + k_n_per_m / s
    return 1.0 / (1.0 / c_ns_per_m + 1.0 / z_bush)


def test_q30_section_is_the_series_impedance_of_damper_and_bush() -> None:
    vd = VehicleData()
    c0 = linear_slope_ns_per_m(vd)
    b0, b1, na1 = bush_q30(vd, c0)
    assert b0 + b1 + na1 == 1 << 30  # DC gain exactly 1
    f = np.array([0.5, 1.0, 2.0, 5.0, 8.0, 12.0])
    z = np.exp(2j * np.pi * f / 200.0)
    h_int = (b0 + b1 / z) / ((1 << 30) - na1 / z)
    assert vd.topmount_k_n_per_m is not None
    h_phys = _series_impedance(f, c0, vd.topmount_k_n_per_m, vd.topmount_c_ns_per_m) / c0
    # bilinear warping stays below 2 % in magnitude and 1 degree up to 12 Hz
    assert np.all(np.abs(np.abs(h_int) / np.abs(h_phys) - 1.0) < 0.02)
    assert np.all(np.abs(np.degrees(np.angle(h_int / h_phys))) < 1.0)
    # the effect it corrects: at 10 Hz the strut transmits ~4 % less damping than c0
    z10 = _series_impedance(np.array([10.0]), c0, vd.topmount_k_n_per_m, 3000.0)[0]
    assert 0.93 < z10.real / c0 < 0.98


def test_rigid_mount_is_the_identity() -> None:
    vd = dataclasses.replace(VehicleData(), topmount_k_n_per_m=None)
    assert bush_q30(vd, 5000.0) == (1 << 30, 0, 0)
