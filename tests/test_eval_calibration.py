"""`shockbench eval --calibration JSON`: the campaign of a calibration variant.

A WORN threshold of 1 LSB (worn_q15 = worn_rough_q15 = 1, the least the calibration allows)
is undercut only by smoothed healths of exactly 0, no damping at all, so the variant confirms
no service damper where the shipped calibration confirms both worn dampers of quick-006
(h = 0.7 and 0.5, class B). A copy of
the shipped file is the same ECU: the same digest and the same metrics. A file that is not a
calibration, or one the batch ECU cannot run, is refused in one line naming it."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from ecu.calibration_io import DEFAULT_CALIBRATION_PATH
from tools.cli import main

RUN = "quick-006"


def _variant(tmp_path: Path, name: str, **fields: int) -> Path:
    data = json.loads(DEFAULT_CALIBRATION_PATH.read_text())
    data.update(fields)
    path = tmp_path / name
    path.write_text(json.dumps(data))
    return path


def _eval(out: Path, *extra: str) -> tuple[dict, dict]:
    assert main(["eval", "--suite", "quick", "--only", RUN, "--out", str(out),
                 "--no-progress", *extra]) == 0
    rep = json.loads((out / "report.json").read_text())
    [run] = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]
    return rep, run


@pytest.mark.timeout(300)
def test_a_calibration_variant_runs_the_campaign_with_that_calibration(tmp_path: Path) -> None:
    rep, run = _eval(tmp_path / "shipped")
    worn = [c for c in run["metrics"]["corners"] if c["health_true"] <= 0.75]
    assert len(worn) == 2 and all(c["confirmed"] for c in worn)

    copy = tmp_path / "copy.json"
    shutil.copyfile(DEFAULT_CALIBRATION_PATH, copy)
    rep_copy, run_copy = _eval(tmp_path / "copy", "--calibration", str(copy))
    assert run_copy["ecu_sha256"] == run["ecu_sha256"]
    assert run_copy["metrics"] == run["metrics"]
    assert f"--calibration {copy}" in run_copy["command"]  # replay reproduces it with it
    assert rep_copy["meta"]["calibration"] == str(copy)

    never = _variant(tmp_path, "never_worn.json", worn_q15=1, worn_rough_q15=1)
    rep_never, run_never = _eval(tmp_path / "never", "--calibration", str(never))
    assert run_never["ecu_sha256"] != run["ecu_sha256"]
    assert not any(c["confirmed"] for c in run_never["metrics"]["corners"])
    assert rep_never["detection_target"]["detected"] == 0
    assert rep["detection_target"]["detected"] == 2
    assert f"ECU calibration: {never}" in (tmp_path / "never" / "report.md").read_text()


def test_a_file_that_is_not_a_calibration_is_refused_by_name(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = json.loads(DEFAULT_CALIBRATION_PATH.read_text())
    del data["worn_q15"]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    assert main(["eval", "--suite", "quick", "--calibration", str(bad),
                 "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert str(bad) in err and "missing field(s) worn_q15" in err and "\n" not in err
    assert main(["eval", "--suite", "quick", "--calibration", str(tmp_path / "none.json"),
                 "--out", str(tmp_path / "o")]) == 2
    assert "not found" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()  # refused before anything ran


def test_a_calibration_beyond_the_batch_ecus_bounds_is_refused(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # 2**20 s of forgetting memory: the normal-equation sums could outgrow int64
    wide = _variant(tmp_path, "wide.json", forget_shift=20)
    assert main(["eval", "--suite", "quick", "--calibration", str(wide),
                 "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert str(wide) in err and "int64" in err and "\n" not in err
