"""The report from hand-made runs: targets judged right, tables, figures, publish."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from tests.test_eval_metrics import NEE, OK, WORN, make_trace
from tools.evaluation import metrics, report


def _run(run_id: str, road: str, health: tuple[float, ...], state: list[int],
         est: list[float], confirm: list[int | None], ind: list[float]) -> dict:
    trace = make_trace(3000, state, est, confirm)  # 300 s
    m = metrics.run_metrics(trace, np.full(60000, 72.0), health)  # 6 km
    spec = {"road_class": road, "speed_profile": "72", "tag": "mc", "model": "full"}
    return {"run_id": run_id, "spec": spec, "metrics": m, "command": f"cmd {run_id}",
            "indicators": [dict.fromkeys(("zu_zs_rms_m", "au_as_ratio", "zu_zs_ratio",
                                          "vrel_10hz_rms_mps"), v) for v in ind]}


def test_report_judges_targets_and_writes_everything(tmp_path: Path) -> None:
    results = [
        # Worn FL caught at 1 km, healthy rest; the indicator separates them in this run...
        _run("r1", "B", (0.6, 1.0, 1.0, 1.0), [WORN, OK, OK, OK], [0.62, 1.0, 0.98, 1.01],
             [500, None, None, None], [2.0, 1.0, 1.0, 1.0]),
        # ...but not here (rougher road: every value higher); RL is in NEE.
        _run("r2", "D", (1.0, 0.7, 1.0, 0.95), [OK, WORN, NEE, OK], [1.0, 0.69, 0.5, 0.96],
             [None, 1000, None, None], [3.0, 2.5, 3.0, 3.0]),
    ]
    rep = report.build(results, {"suite": "test", "command": "x", "date": "today"})
    t = rep["targets"]
    assert t["zero_false_service"]["pass"]
    assert t["detect_probability_A_D_10km"]["value"] == 1.0  # 2 of 2
    assert t["median_distance_to_detect_km"]["value"] == 1.5  # 1 and 2 km
    # Valid errors: 0.02, 0, 0.02, 0.01, 0, 0.01, 0.01 (RL of r2 not valid): p95 < 0.05.
    assert t["valid_error_p95"]["pass"]
    assert rep["shockbench_side_by_side"] == {"detection": 1.0, "false_alarm": 0.0,
                                              "worn": 2, "healthy": 6}
    thesis = rep["thesis_indicators"]["au_as_ratio"]
    assert thesis["detection"] == 1.0 and thesis["false_alarm"] > 0  # no clean cut exists
    assert rep["no_verdict"]["road_class=D"]["verdict_not_enough_excitation"] == 1
    md = report.write(rep, results, tmp_path / "out")
    text = md.read_text()
    assert "| worn (h <= 0.75) | 0 | 2 |" in text
    assert "- r2: `cmd r2`" in text or "- r1: `cmd r1`" in text
    for name in ("error", "detection", "indicators", "states", "error_distance"):
        assert (tmp_path / "out" / f"{name}.png").stat().st_size > 1000
    json.loads((tmp_path / "out" / "report.json").read_text())
    pub = report.publish(md, tmp_path / "docs" / "results.md")
    assert "](results/detection.png)" in pub.read_text()
    assert (tmp_path / "docs" / "results" / "detection.png").is_file()


def test_a_false_dtc_fails_the_target() -> None:
    r = _run("r", "A", (1.0, 1.0, 1.0, 1.0), [WORN, OK, OK, OK], [0.7, 1.0, 1.0, 1.0],
             [100, None, None, None], [1.0] * 4)
    rep = report.build([r], {"suite": "test", "command": "x", "date": "today"})
    assert not rep["targets"]["zero_false_service"]["pass"]
    assert rep["false_alarms"]["runs"] == ["r"]
    assert rep["worst_runs"][0]["false_dtc"]


def test_detection_and_error_split_by_load_envelope_and_stop_clearance(tmp_path: Path) -> None:
    # Rear loads count at their front equivalent, load * 566 / 480: 542 kg -> 639.1 kg
    # (inside 500-640), 543 kg -> 640.3 kg (outside); the front's 640 kg edge is inside.
    a = _run("a", "B", (0.6, 1.0, 0.7, 1.0), [OK, OK, WORN, OK], [0.9, 1.0, 0.7, 1.0],
             [None, None, 800, None], [1.0] * 4)
    b = _run("b", "C", (1.0, 0.7, 1.0, 0.5), [OK, WORN, OK, OK], [1.0, 0.72, 1.0, 0.8],
             [None, 900, None, None], [1.0] * 4)
    a["spec"].update(load_front_kg=700.0, load_rear_kg=542.0)
    b["spec"].update(load_front_kg=640.0, load_rear_kg=543.0)
    rep = report.build([a, b], {"suite": "test", "command": "x", "date": "today"})
    inside, outside = rep["detection_by_load_envelope"].values()
    assert (inside["corners"], inside["detected"]) == (2, 2)  # a RL, b FR
    assert (outside["corners"], outside["detected"]) == (2, 0)  # a FL (700 kg), b RR
    # Static clearance = 27 mm free travel - sag on the nominal spring: a's front corners
    # (700 kg) rest 19.93 mm into the bumper; 542 / 543 kg rears and 640 kg fronts keep
    # 3.61 / 3.24 / 1.08 mm. Every damper (all have an estimate) is grouped.
    groups = rep["error_by_stop_clearance"]
    assert list(groups) == ["on the stop (< 0 mm)", "0-7 mm"]
    assert groups["on the stop (< 0 mm)"]["corners"] == 2  # a FL, a FR
    assert groups["0-7 mm"]["corners"] == 6
    text = report.write(rep, [a, b], tmp_path / "out").read_text()
    assert "| front-equivalent load 500-640 kg | 2 | 2 | 1.000 |" in text
    assert "By static clearance to the bumpstop:" in text
