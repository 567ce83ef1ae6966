"""Variant coding (`--corners`): a log of fewer corners, such as a quarter-car rig.

The thesis's own model is one front corner. Its data, exported as CSV with the FL columns
only, imports to a log of ACCEL_FL frames. Coded for all four corners, the ECU reports the
three others lost and never judges the front axle; coded `--corners FL`, it judges FL alone,
as a quarter car, and the plant's true health is the expectation.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from dbc import load_database
from ecu.batch import BatchEcu
from ecu.calibration_io import load_calibration
from ecu.core.pipeline import EcuCore
from tools.cli import main
from tools.replay.engine import replay_file

CAL = load_calibration()


def _one_corner_log(tmp_path: Path, health: float, seed: int) -> Path:
    csv, log = tmp_path / f"fl_{health}.csv", tmp_path / f"fl_{health}.log"
    assert main(["simulate", "--model", "quarter", "--corners", "fl", "--road", "C",
                 "--speed-kph", "80", "--duration-s", "150", "--seed", str(seed),
                 "--sensor", "mems", "--health", f"FL={health}", "--csv", str(csv)]) == 0
    header = csv.read_text().splitlines()[0]
    assert header == "time_s,speed_kph,body_fl,wheel_fl,ride_fl"
    assert main(["import-csv", str(csv), "-o", str(log)]) == 0
    return log


def _replay(log: Path, capsys: pytest.CaptureFixture[str], *extra: str) -> dict:
    capsys.readouterr()
    assert main(["replay", str(log), "--json", *extra]) == 0
    return json.loads(capsys.readouterr().out)


def _failing(doc: dict) -> list[str]:
    return [d["code"] for d in doc["dtcs"] if d["status"] & 0x01]  # testFailed


@pytest.mark.timeout(300)
def test_a_one_corner_log_is_judged_as_a_quarter_car_with_corners_fl(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    worn = _one_corner_log(tmp_path, 0.7, seed=5)
    assert "quarter-car rig or model, replay with --corners FL" in capsys.readouterr().out
    coded = _replay(worn, capsys, "--corners", "FL")
    fl = coded["corners"]["FL"]
    assert fl["service_damper"] and fl["confirmed_at_s"] is not None, fl
    assert abs(fl["health_pct"] / 100 - 0.7) <= 0.05, fl
    assert list(coded["corners"]) == ["FL"] and coded["corners_without_samples"] == [
        "FR", "RL", "RR"]
    assert _failing(coded) == ["C1A00-92"]  # the FL damper; no sensor DTC of any corner

    plain = _replay(worn, capsys)  # coded for four corners: the others are lost
    assert not plain["corners"]["FL"]["service_damper"]
    assert plain["corners"]["FL"]["state"] == "LEARNING"
    assert sorted(_failing(plain)) == ["C1A11-87", "C1A12-87", "C1A13-87"]  # frame lost
    assert main(["replay", str(worn)]) == 0
    assert "replay with --corners FL" in capsys.readouterr().out

    healthy = _replay(_one_corner_log(tmp_path, 1.0, seed=6), capsys, "--corners", "fl")
    fl = healthy["corners"]["FL"]
    assert not fl["service_damper"] and fl["state"] == "OK", fl
    assert abs(fl["health_pct"] / 100 - 1.0) <= 0.05, fl
    assert _failing(healthy) == []


@pytest.mark.timeout(300)
def test_a_corner_not_fitted_sends_no_status_and_the_batch_form_refuses_the_coding(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = _one_corner_log(tmp_path, 0.7, seed=5)
    core = EcuCore(CAL, fitted=(True, False, False, False))
    result = replay_file(log, core=core, keep_outputs=True, engine="auto")
    assert result.engine == "streaming" and "four fitted corners" in str(result.engine_reason)
    names = {m.arbitration_id for m in result.outputs}
    db = load_database()
    status_ids = {db.get_message_by_name(f"DAMPER_STATUS_{c}").frame_id
                  for c in ("FL", "FR", "RL", "RR")}
    assert names & status_ids == {db.get_message_by_name("DAMPER_STATUS_FL").frame_id}
    four = tmp_path / "four.log"  # a four-corner log coded FL: the others report nothing
    assert main(["simulate", "--model", "quarter", "--road", "C", "--speed-kph", "80",
                 "--duration-s", "20", "--sensor", "mems", "--log", str(four)]) == 0
    coded = _replay(four, capsys, "--corners", "FL")
    assert list(coded["corners"]) == ["FL"] and coded["corners_without_samples"] == []
    with pytest.raises(ValueError, match="four fitted corners"):
        BatchEcu.from_core(EcuCore(CAL, fitted=(True, False, False, False)))
    assert main(["replay", str(log), "--corners", "FL", "--engine", "batch"]) == 2
    assert "four fitted corners" in capsys.readouterr().err


def test_impossible_codings_are_refused(capsys: pytest.CaptureFixture[str]) -> None:
    for bad in ((False, False, False, False), (True, True, True)):
        with pytest.raises(ValueError, match="fitted"):
            EcuCore(CAL, fitted=bad)  # type: ignore[arg-type]
    for text, why in (("FX", "unknown: FX"), ("FL,FL", "named twice"), (",", "comma list")):
        assert main(["replay", "nonexistent.log", "--corners", text]) == 2
        assert why in capsys.readouterr().err
