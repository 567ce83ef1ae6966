"""The ECU on data from a second simulator written independently of `plant/` (second_sim.py).

The simulator is checked first (ISO 8608 road PSD, static equilibrium, accelerometer reading
at rest); then its CSV files go the way measured data does: `shockbench import-csv`, then
`shockbench replay --json`.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from tests import second_sim
from tools import csv_import
from tools.cmd_bench import SHOCKBENCH_CMD
from tools.evaluation.ecurun import run_ecu

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("road_class", ["A", "C"])
def test_road_has_the_iso8608_psd(road_class: str) -> None:
    drive = second_sim.Drive(road_class=road_class, speed_kph=72.0, duration_s=400.0)
    road_m = second_sim.simulate_corner(second_sim.Corner(), drive, seed=3)["road_m"]
    speed_mps = 20.0
    f_hz, psd_t = signal.welch(road_m, fs=second_sim.OUT_RATE_HZ, nperseg=2**14)
    n_cpm, gd_m3 = f_hz / speed_mps, psd_t * speed_mps  # temporal -> spatial PSD
    gd_n0 = {"A": 16e-6, "C": 256e-6}[road_class]  # ISO 8608 Table 1, typed again here
    for n in (0.05, 0.1, 0.3, 1.0, 2.0):
        band = (n_cpm > n / 1.2) & (n_cpm < n * 1.2)
        envelope = 1.0 / (1.0 + (n * second_sim.ENVELOPE_LENGTH_M) ** 2)  # tyre patch LP
        expected = gd_n0 * (0.1 / n) ** 2 * envelope
        assert gd_m3[band].mean() == pytest.approx(expected, rel=0.2), n


@pytest.mark.parametrize("load_kg", [500.0, 566.0, 620.0])
def test_corner_at_rest_is_in_equilibrium(load_kg: float) -> None:
    corner = second_sim.Corner(load_kg=load_kg, friction_n=0.0)
    drive = second_sim.Drive()
    x_static = (corner.ms_design_kg - load_kg) * second_sim.G_MPS2 / corner.ks_n_per_m
    assert -x_static < drive.stop_gap_compression_m  # these loads stay off the bumpstop
    state = np.array([x_static, 0.0, 0.0, 0.0, 0.0, 0.0])  # wheel at 0, tyre preloaded
    p = second_sim.parameters(corner, drive)
    deriv = np.empty(6)
    second_sim._deriv(state, 0.0, p, second_sim.TABLE_V_MPS, second_sim.TABLE_REBOUND_N,
                      second_sim.TABLE_COMPRESSION_N, deriv)
    np.testing.assert_allclose(deriv, 0.0, atol=1e-9)


def test_accelerometers_read_specific_force_plus_bias() -> None:
    """Over a drive the body's mean acceleration is zero, so its sensor's mean reading is
    +g plus the sensor bias: it measures specific force, not acceleration."""
    corner = second_sim.Corner(body_bias_mps2=0.15, wheel_bias_mps2=-0.10)
    sig = second_sim.simulate_corner(corner, second_sim.Drive(duration_s=200.0), seed=4)
    assert sig["body"].mean() == pytest.approx(9.80665 + 0.15, abs=0.01)
    assert sig["wheel"].mean() == pytest.approx(9.80665 - 0.10, abs=0.02)


def test_a_sensitivity_error_scales_the_reading_before_the_bias() -> None:
    """The same drive and noise draws with +2 % / -1.5 % sensitivity: each reading minus its
    bias is exactly (1 + e) times the error-free one's."""
    drive = second_sim.Drive(duration_s=20.0)
    base = second_sim.Corner(noise_rms_mps2=0.0)
    off = second_sim.simulate_corner(base, drive, seed=5)
    scaled = second_sim.simulate_corner(
        second_sim.Corner(noise_rms_mps2=0.0, body_scale_error=0.02, wheel_scale_error=-0.015),
        drive, seed=5)
    for name, bias, e in (("body", base.body_bias_mps2, 0.02),
                          ("wheel", base.wheel_bias_mps2, -0.015)):
        np.testing.assert_allclose(scaled[name] - bias, (1 + e) * (off[name] - bias),
                                   rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(scaled["travel_m"], off["travel_m"])


def _shockbench(*argv: str) -> subprocess.CompletedProcess[str]:
    proc = subprocess.run([*SHOCKBENCH_CMD, *argv], cwd=REPO, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    return proc


def test_csv_from_the_second_simulator_through_import_and_replay(tmp_path: Path) -> None:
    """Thesis damper tables: nominal (FL), degraded 30 % (FR, Table 3.4: h = 0.7); rear
    0.9 and 0.5. Healthy corners get no service damper, worn ones a confirmed one, and
    every final estimate lies within the requirement's 0.05."""
    health = {"fl": 1.0, "fr": 0.7, "rl": 0.9, "rr": 0.5}
    corners = {c: second_sim.Corner(health=h) if c[0] == "f" else
               second_sim.rear_corner(health=h) for c, h in health.items()}
    drive = second_sim.Drive(road_class="B", speed_kph=70.0, duration_s=300.0, seed=2)
    csv_path, log_path = tmp_path / "drive.csv", tmp_path / "drive.log"
    second_sim.write_csv(csv_path, drive, corners)
    _shockbench("import-csv", str(csv_path), "-o", str(log_path))
    result = json.loads(_shockbench("replay", str(log_path), "--json").stdout)
    for c, h in health.items():
        verdict = result["corners"][c.upper()]
        assert verdict["service_damper"] == (h <= 0.75), (c, verdict)
        assert verdict["health_pct"] / 100 == pytest.approx(h, abs=0.05), (c, verdict)
        if h <= 0.75:
            assert verdict["distance_km"] <= 5.0, (c, verdict)


def test_heavy_corners_resting_near_the_bumpstop_get_no_service_damper() -> None:
    """Fronts at 640 kg sit 0.8 mm from the thesis's 27 mm bumpstop contact, rears (543 kg)
    3 mm: the spring term stiffens, and load and h read ~25 % low together. With every
    damper at h = 0.9 none may be a service damper (the 560 / 490 kg WORN reference of
    before confirmed the fronts after 0.6 and 2.3 km of this drive)."""
    drive = second_sim.Drive(road_class="A", speed_kph=30.0, duration_s=600.0, seed=8002)
    rear_load = 640.0 * second_sim.REAR_MS_DESIGN_KG / second_sim.MS_DESIGN_KG
    corners = {"fl": second_sim.Corner(health=0.9, load_kg=640.0, friction_n=0.0),
               "fr": second_sim.Corner(health=0.9, load_kg=640.0, friction_n=0.0),
               "rl": second_sim.rear_corner(health=0.9, load_kg=rear_load, friction_n=0.0),
               "rr": second_sim.rear_corner(health=0.9, load_kg=rear_load, friction_n=0.0)}
    sig = second_sim.simulate_drive(drive, corners)
    samples = csv_import.to_bus_samples(second_sim.measured(sig))
    trace = run_ecu(samples, batch=True)
    confirmed = (trace.damper_dtc_status & 0x08) != 0
    assert not confirmed.any(), confirmed.any(axis=0)
    assert not (trace.state == 3).any()  # not even a WORN verdict that heals
