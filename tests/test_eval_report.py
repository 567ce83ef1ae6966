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
