"""EcuCore contract: shapes, determinism, sensor faults, pathological inputs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ecu.calibration_io import CalibrationError, load_calibration
from ecu.core.dtc import DTC_CODES
from ecu.core.estimator import INIT, SENSOR_FAULT
from ecu.core.pipeline import DTC_SNAPSHOT_WORDS, CoreInput, EcuCore
from tools.cli import main

CAL = load_calibration()


def _run(core: EcuCore, body: np.ndarray, wheel: np.ndarray, ok=(True,) * 4):
    out = None
    for t in range(body.shape[0]):
        out = core.step(CoreInput(t, tuple(int(v) for v in body[t]),
                                  tuple(int(v) for v in wheel[t]), ok, 60 * 128))
    return out


def test_output_contract_and_determinism() -> None:
    rng = np.random.default_rng(3)
    body = (2048 + rng.normal(0, 60, (400, 4))).astype(int)
    wheel = (2048 + rng.normal(0, 600, (400, 4))).astype(int)
    a = _run(EcuCore(CAL), body, wheel)
    b = _run(EcuCore(CAL), body, wheel)
    assert a == b
    assert len(a.corners) == 4 and a.dtc_codes == DTC_CODES
    assert len(a.dtc_status) == len(DTC_CODES)
    assert all(c.state == INIT for c in a.corners)  # still warming up after 2 s


def test_stuck_sensor_reports_sensor_fault_not_worn() -> None:
    rng = np.random.default_rng(4)
    n = 800
    body = (2048 + rng.normal(0, 60, (n, 4))).astype(int)
    wheel = (2048 + rng.normal(0, 600, (n, 4))).astype(int)
    wheel[:, 1] = 2100  # FR wheel sensor stuck
    out = _run(EcuCore(CAL), body, wheel)
    assert out.corners[1].state == SENSOR_FAULT
    assert out.corners[0].state != SENSOR_FAULT


def test_full_scale_and_missing_frames_never_crash_and_count_saturation() -> None:
    n = 600
    body = np.full((n, 4), 32767)
    wheel = np.tile(np.array([32767, -32768]), (n // 2, 4 // 1))[:, :4]
    wheel = np.where(np.arange(n)[:, None] % 2 == 0, 32767, -32768) * np.ones((1, 4), int)
    core = EcuCore(CAL)
    out = _run(core, body, wheel, ok=(True, False, True, True))
    for c in out.corners:
        assert 0 <= c.health_q15 <= 0xFFFF and 0 <= c.saturation_count <= 255
    assert all(c.state != 3 for c in out.corners)  # never WORN from garbage


def test_snapshot_roundtrip() -> None:
    """A restart restores the DTC words as stored and counts one more operation cycle
    (the freeze frames' cycle count, the third word after the DTC words)."""
    core = EcuCore(CAL)
    snap = core.dtc_snapshot()
    again = EcuCore(CAL, snap).dtc_snapshot()
    n = DTC_SNAPSHOT_WORDS
    assert again[:n] == snap[:n] and len(again) == len(snap)
    assert (snap[n + 2], again[n + 2]) == (0, 1)
    assert again[n + 3:] == snap[n + 3:]
    assert EcuCore(CAL, snap[:n]).dtc_snapshot()[:n] == snap[:n]  # stored before freeze frames


def test_calibrate_cli_reproduces_shipped_file(tmp_path: Path) -> None:
    out = tmp_path / "cal.json"
    assert main(["calibrate", "-o", str(out)]) == 0
    shipped = Path(__file__).resolve().parents[1] / "ecu" / "calibration" / "default.json"
    assert json.loads(out.read_text()) == json.loads(shipped.read_text())
    assert load_calibration(out) == CAL


def test_bad_calibration_file_is_a_named_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"bp_shift": 7}))
    with pytest.raises(CalibrationError, match="missing field"):
        load_calibration(bad)
    bad.write_text("{not json")
    with pytest.raises(CalibrationError, match="bad.json"):
        load_calibration(bad)


@pytest.mark.parametrize(("field", "value", "match"), [
    ("worn_rough_q15", 27000, "worn_rough_q15 <= worn_q15"),  # laxer than the plain threshold
    ("rough_worn_stop_frac_q15", 1000, "rough_stop_frac_q15 <= rough_worn_stop_frac_q15"),
])
def test_an_impossible_rough_band_is_a_named_error(tmp_path: Path, field: str, value: int,
                                                    match: str) -> None:
    data = json.loads((Path(__file__).resolve().parents[1] / "ecu" / "calibration"
                       / "default.json").read_text())
    data[field] = value
    bad = tmp_path / "band.json"
    bad.write_text(json.dumps(data))
    with pytest.raises(CalibrationError, match=match):
        load_calibration(bad)
