"""`shockbench calibrate --vehicle / --set`: another car's calibration from its own data.

Independent expectations: the printed defaults calibrate to the shipped file; the damper
table's remainder R(v) = F(v) / c0 - v does not change when every force is doubled (c0,
a least-squares slope, doubles with them) while the health gain Ks / c0 halves; a static
load per ride-height count is Ks x 0.05 mm / g; bad vehicle data is refused in one line
naming the field."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ecu.batch import BatchEcu
from ecu.calibration_io import DEFAULT_CALIBRATION_PATH, load_calibration
from ecu.core.pipeline import EcuCore
from tools.cli import main

REM_FIELDS = ("rem_v_q8v", "rem_comp_q8v", "rem_reb_q8v", "rem_slope_comp_q16",
              "rem_slope_reb_q16")


def _calibrate(tmp_path: Path, name: str, *args: str) -> dict:
    out = tmp_path / name
    assert main(["calibrate", *args, "-o", str(out)]) == 0
    data = json.loads(out.read_text())
    data.pop("_comment")
    return data


def _shipped() -> dict:
    data = json.loads(DEFAULT_CALIBRATION_PATH.read_text())
    data.pop("_comment")
    return data


def test_the_printed_vehicle_data_calibrate_to_the_shipped_file(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["calibrate", "--print-vehicle"]) == 0
    vehicle = json.loads(capsys.readouterr().out)
    assert vehicle["ks_n_per_m"] == [28000.0, 28000.0, 26000.0, 26000.0]
    path = tmp_path / "car.json"
    path.write_text(json.dumps(vehicle))
    assert _calibrate(tmp_path, "cal.json", "--vehicle", str(path)) == _shipped()


def test_doubling_every_damper_force_halves_the_health_gain_and_keeps_the_remainder(
        tmp_path: Path) -> None:
    shipped = _shipped()
    vehicle_path = tmp_path / "stiff_damper.json"
    defaults = {"rebound_n": [421, 735, 1303, 1649, 2127, 2362, 2744],
                "compression_n": [284, 343, 461, 627, 862, 1000, 1196]}  # thesis Table 3.2
    vehicle_path.write_text(json.dumps({k: [2 * f for f in v] for k, v in defaults.items()}))
    stiff = _calibrate(tmp_path, "stiff.json", "--vehicle", str(vehicle_path))
    for field in REM_FIELDS:
        assert stiff[field] == pytest.approx(shipped[field], abs=1), field
    assert stiff["health_gain_q16"] == pytest.approx(
        [g / 2 for g in shipped["health_gain_q16"]], abs=1)
    for field in ("ms_gain_q16", "travel_per_kg_q8x", "lp_stage_q31", "rh_kg_per_raw_q16"):
        assert stiff[field] == shipped[field], field  # nothing of the spring or filters


def test_a_stiffer_front_spring_gives_the_load_per_ride_height_count_ks_lsb_over_g(
        tmp_path: Path) -> None:
    cal = _calibrate(tmp_path, "front.json", "--set", "ks_n_per_m=[30800,30800,26000,26000]")
    lsb_m, g = 0.00005, 9.80665  # RIDE_HEIGHT's 0.05 mm; standard gravity
    expected_q16 = [round(k * lsb_m / g * 65536) for k in (30800, 30800, 26000, 26000)]
    assert cal["rh_kg_per_raw_q16"] == expected_q16
    shipped = _shipped()
    assert cal["ms_gain_q16"][:2] == pytest.approx(
        [1.1 * m for m in shipped["ms_gain_q16"][:2]], abs=1)
    assert cal["ms_gain_q16"][2:] == shipped["ms_gain_q16"][2:]


def test_another_damper_table_calibrates_and_the_batch_ecu_runs_it(tmp_path: Path) -> None:
    out = tmp_path / "short_table.json"
    assert main(["calibrate", "--set", "velocity_mps=0.1,0.5,1.0", "--set",
                 "rebound_n=600,1600,2400", "--set", "compression_n=300,700,1000",
                 "-o", str(out)]) == 0
    cal = load_calibration(out)
    assert len(cal.rem_v_q8v) == 4  # the origin and three breakpoints
    BatchEcu.from_core(EcuCore(cal))  # within the kernel's bounds (ValueError otherwise)
    assert "--set velocity_mps=0.1,0.5,1.0" in json.loads(out.read_text())["_comment"]


@pytest.mark.parametrize("args, text", [
    (["--set", "spring=1"], "unknown field(s) spring"),
    (["--set", "ks_n_per_m=-28000,28000,26000,26000"], "ks_n_per_m must be > 0"),
    (["--set", "ks_n_per_m=28000,26000"], "ks_n_per_m: expected 4 values"),
    (["--set", "lp_hz=150"], "lp_hz must be in (0, 100) Hz"),
    (["--set", "bp_shift=6.5"], "bp_shift: expected an integer"),
    (["--set", "velocity_mps=0.1,0.5"], "the same number of breakpoints"),
    (["--set", "rebound_n=[900,800,1303,1649,2127,2362,2744]"], "must not fall"),
    (["--set", "worn=0.9"], "0 < worn_rough <= worn < ok <= 1"),
    (["--set", "lp_hz"], "expected FIELD=VALUE"),
    (["--vehicle", "/nonexistent/car.json"], "no such file"),
])
def test_bad_vehicle_data_is_refused_in_one_line(args: list[str], text: str,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["calibrate", *args]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert text in err and "\n" not in err and captured.out == ""


def test_a_vehicle_file_that_is_not_an_object_is_refused(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "car.json"
    path.write_text("[1, 2]")
    assert main(["calibrate", "--vehicle", str(path)]) == 2
    assert "expected a JSON object" in capsys.readouterr().err
