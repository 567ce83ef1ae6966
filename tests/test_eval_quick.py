"""The quick evaluation suite through the CLI, with regression thresholds.

The thresholds are what the ECU achieved when they were set (quick suite, 2026-12-20,
fifth setting, session 13: 0 false DTCs, 9 of 14 worn dampers on classes A-D detected,
median 1.55 km, valid-estimate error p50 0.030 / p95 0.066, 32 of 56 dampers with a final
estimate; session 12's ECU: 9, 1.55 km, 0.031 / 0.081, 32; session 11's ECU: 9, 1.55 km,
0.032 / 0.092, 36; 2026-12-12 with the top-mount bush term: 3 of 14, 1.55 km, 0.028 /
0.099, 29; first setting 3 of 14, 1.1 km, 0.044 / 0.161, 19), loosened by a margin;
tighten them as the estimator improves.
About 10-100 s on 2 cores (numba caches).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tools.cli import main


@pytest.mark.timeout(400)
def test_quick_suite_meets_regression_thresholds(tmp_path: Path) -> None:
    out = tmp_path / "quick"
    assert main(["eval", "--suite", "quick", "--jobs", "2", "--out", str(out),
                 "--no-progress"]) == 0
    rep = json.loads((out / "report.json").read_text())
    assert (out / "report.md").is_file() and (out / "detection.png").is_file()
    assert rep["meta"]["runs"] == 14 and rep["meta"]["corners"] == 56
    # Hard requirement: never a false service-damper DTC on h >= 0.9.
    assert rep["false_alarms"]["false_dtcs"] == 0, rep["false_alarms"]["runs"]
    sd = rep["false_sensor_dtcs"]  # no sensor of the campaign is faulty
    assert sd["corners"] == 56 and sd["with_sensor_dtc"] == 0, sd["runs"]
    lamp = rep["false_amber_lamps"]  # cars with every damper >= 0.9
    assert lamp["healthy_cars"] >= 1 and lamp["lamp_on"] == 0, lamp["runs"]
    det = rep["detection_target"]
    assert det["corners"] == 14
    # Measured at 980b576: 9 detected, median 1.55 km, 32 corners with an estimate, p50
    # 0.030, p95 0.066 (at 14f8e66: 9, 1.55 km, 32, 0.031, 0.081).
    assert det["detected"] >= 8
    assert det["distance_p50_km"] <= 3.0
    err = rep["error_all"]
    assert err["with_estimate"] >= 28
    assert err["samples_p50"] <= 0.035
    assert err["samples_p95"] <= 0.075
    # Shockbench beats every thesis indicator's best threshold on false alarms.
    ecu = rep["shockbench_side_by_side"]
    worst_thesis = min(v["false_alarm"] for v in rep["thesis_indicators"].values())
    assert ecu["false_alarm"] < worst_thesis
    # Every worst run comes with a command that reproduces it.
    assert all("shockbench simulate" in w["command"] for w in rep["worst_runs"])
