"""Evaluation metrics on hand-made ECU traces with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from tools.evaluation import indicators, metrics
from tools.evaluation.ecurun import CDTC, EcuTrace

OK, WORN, NEE, RTR, LEARNING = 2, 3, 4, 5, 1


def make_trace(n_rows: int, state: list[int], health: list[float],
               confirm_row: list[int | None]) -> EcuTrace:
    """Rows every 20 ticks (0.1 s); corner c in `state[c]` throughout after row 0, health
    `health[c]`, DTC confirmed from `confirm_row[c]` on."""
    tick = np.arange(n_rows) * 20
    st = np.tile(np.array(state), (n_rows, 1))
    st[0] = LEARNING
    hq = np.tile(np.round(np.array(health) * 32768).astype(int), (n_rows, 1))
    dtc = np.full((n_rows, 4), 0x50)
    for c, r in enumerate(confirm_row):
        if r is not None:
            dtc[r:, c] = 0x50 | CDTC | 0x01
    return EcuTrace(tick, st, hq, np.full((n_rows, 4), 190), dtc)


def test_distance_and_time_to_detect_at_constant_speed() -> None:
    # 72 km/h = 20 m/s; 100 s = 2000 m; confirmed at row 500 = tick 10000 = 50 s = 1.0 km.
    n_ticks = 20000
    speed = np.full(n_ticks, 72.0)
    trace = make_trace(1000, [WORN, OK, OK, OK], [0.7, 1.0, 1.0, 1.0], [500, None, None, None])
    m = metrics.run_metrics(trace, speed, (0.7, 1.0, 1.0, 1.0))
    assert m["distance_km"] == pytest.approx(2.0)
    fl = m["corners"][0]
    assert fl["detect_time_s"] == pytest.approx(50.0)
    assert fl["detect_distance_km"] == pytest.approx(1.0)
    assert fl["confirmed"] and not fl["false_dtc"]
    assert fl["verdict"] == "service"
    assert fl["final_error"] == pytest.approx(0.0, abs=1e-4)
    assert m["corners"][1]["detect_distance_km"] is None
    assert m["corners"][1]["verdict"] == "ok"
    # 999 rows in WORN, one in LEARNING, 0.1 s each.
    assert fl["state_time_s"] == {"LEARNING": pytest.approx(0.1), "WORN": pytest.approx(99.9)}


def test_distance_with_a_ramp_matches_the_integral() -> None:
    # 0 -> 36 km/h linearly over 100 s: distance = 0.5 * 10 m/s * 100 s = 500 m.
    speed = np.linspace(0.0, 36.0, 20000, endpoint=False)
    d = metrics.distance_km(speed)
    assert d[-1] == pytest.approx(0.5, rel=1e-3)


def test_health_error_uses_only_valid_states() -> None:
    # FL reports 0.8 in OK for a truth of 0.75 -> error 0.05; FR is in NEE with a wild 0.2.
    trace = make_trace(100, [OK, NEE, RTR, OK], [0.8, 0.2, 0.3, 0.9], [None] * 4)
    m = metrics.run_metrics(trace, np.full(2000, 50.0), (0.75, 1.0, 1.0, 1.0))
    fl, fr, rl, rr = m["corners"]
    assert fl["final_error"] == pytest.approx(0.05, abs=1e-4)
    assert fl["valid_error_p95"] == pytest.approx(0.05, abs=1e-4)
    assert fr["final_error"] is None and fr["valid_error_p95"] is None
    assert fr["verdict"] == "not enough excitation"
    assert rl["verdict"] == "road too rough"
    assert rr["final_error"] == pytest.approx(-0.1, abs=1e-4)


def _result(run_id: str, health: tuple[float, ...], trace: EcuTrace, n_ticks: int,
            road: str = "B", kph: float = 72.0) -> dict:
    m = metrics.run_metrics(trace, np.full(n_ticks, kph), health)
    spec = {"road_class": road, "speed_profile": f"{kph:g}", "tag": "mc", "model": "full"}
    return {"run_id": run_id, "spec": spec, "metrics": m, "command": "x",
            "indicators": [dict.fromkeys(indicators.INDICATORS, 1.0)] * 4}


def test_false_alarms_per_1000_h_and_confusion() -> None:
    # Two runs of 1800 s (0.5 h) each; 7 healthy dampers (h >= 0.9) -> 3.5 damper-hours;
    # one false DTC (run b, FR, h = 0.95) -> 1000 / 3.5 = 285.714 per 1000 h.
    ta = make_trace(100, [OK, OK, OK, WORN], [1.0, 1.0, 0.9, 0.7], [None, None, None, 50])
    tb = make_trace(100, [OK, WORN, NEE, OK], [1.0, 0.8, 0.9, 0.9], [None, 40, None, None])
    ra = _result("a", (1.0, 1.0, 0.9, 0.7), ta, 360000)
    rb = _result("b", (1.0, 0.95, 0.9, 0.9), tb, 360000)
    rows = metrics.corner_rows([ra, rb])
    fa = metrics.false_alarms(rows)
    assert fa["healthy_corners"] == 7
    assert fa["false_dtcs"] == 1
    assert fa["corner_hours"] == pytest.approx(3.5)
    assert fa["per_1000_h"] == pytest.approx(1000 / 3.5, rel=1e-4)
    # Poisson 95 % upper bound for 1 event: 4.7439 (tables of Poisson confidence limits).
    assert fa["per_1000_h_upper95"] == pytest.approx(1000 * 4.7439 / 3.5, rel=1e-3)
    assert fa["runs"] == ["b"]
    table = metrics.confusion(rows)
    healthy, _, worn = metrics.TRUTH_CLASSES
    assert table[healthy]["ok"] == 5
    assert table[healthy]["service"] == 1
    assert table[healthy]["not enough excitation"] == 1
    assert table[worn]["service"] == 1
    assert sum(sum(r.values()) for r in table.values()) == 8


def test_zero_false_alarms_upper_bound_is_rule_of_three() -> None:
    t = make_trace(10, [OK] * 4, [1.0] * 4, [None] * 4)
    rows = metrics.corner_rows([_result("a", (1.0,) * 4, t, 720000)])  # 4 x 1 h
    fa = metrics.false_alarms(rows)
    assert fa["false_dtcs"] == 0 and fa["per_1000_h"] == 0.0
    assert fa["per_1000_h_upper95"] == pytest.approx(1000 * 2.9957 / 4.0, rel=1e-3)


def test_detection_curve_and_target() -> None:
    # 72 km/h: row r -> r * 2 m. Worn FL confirmed at row 1000 (2 km) in run a, at row 4000
    # (8 km) in run b; run c (class E) never confirms. 10 km limit: 2 of 3 on A-E, 2 of 2 A-D.
    runs = []
    for name, row, road in (("a", 1000, "B"), ("b", 4000, "C"), ("c", None, "E")):
        t = make_trace(6000, [WORN, OK, OK, OK], [0.7, 1.0, 1.0, 1.0], [row, None, None, None])
        runs.append(_result(name, (0.7, 1.0, 1.0, 1.0), t, 120000, road=road))
    rows = metrics.corner_rows(runs)
    curve = metrics.detection_curve(rows)
    assert curve["0.7"]["corners"] == 3 and curve["0.7"]["detected"] == 2
    assert curve["0.7"]["probability"] == pytest.approx(2 / 3, abs=1e-4)
    assert curve["0.7"]["distance_p50_km"] == pytest.approx(5.0)
    assert curve["1"]["detected"] == 0
    target = metrics.detection_target(rows)
    assert target["corners"] == 2 and target["probability"] == 1.0
    assert metrics.detection_target(rows, max_km=5.0)["probability"] == 0.5


def test_best_threshold_finds_the_separating_cut() -> None:
    worn = [3.0, 4.0, 5.0, 2.5]
    healthy = [1.0, 2.0, 2.2, 2.6]
    b = indicators.best_threshold(worn, healthy)
    # Cut at 2.35 ("above"): worn 3 of 4 caught... no: 2.5 > 2.35 too, so all 4 caught, and
    # healthy 2.6 is the one false alarm; the cut 2.8 catches 3 of 4 with none. J = 0.75 both;
    # the tie goes to fewer false alarms.
    assert b["side"] == "above"
    assert b["threshold"] == pytest.approx(2.8)
    assert b["detection"] == 0.75 and b["false_alarm"] == 0.0
    assert b["detection_at_zero_false_alarm"] == 0.75
    low = indicators.best_threshold([-x for x in worn], [-x for x in healthy])
    assert low["side"] == "below" and low["threshold"] == pytest.approx(-2.8)


def test_indicator_of_a_pure_10hz_relative_velocity() -> None:
    # vu - vs = A sin(2 pi 10 t): the 8-12 Hz band keeps it all, rms = A / sqrt(2);
    # zu - zs = A / (2 pi 10) (1 - cos): rms of the AC part = A / (2 pi 10 sqrt 2).
    rate, a = 200.0, 0.1
    t = np.arange(0, 30, 1 / rate)
    vrel = a * np.sin(2 * np.pi * 10 * t)
    zrel = a / (2 * np.pi * 10) * (1 - np.cos(2 * np.pi * 10 * t))
    truth = {"zs_fl_m": np.zeros_like(t), "zu_fl_m": zrel, "vs_fl_mps": np.zeros_like(t),
             "vu_fl_mps": vrel}
    body = 9.81 + 0.5 * np.sin(2 * np.pi * 1.2 * t)
    wheel = 9.81 + 5.0 * np.sin(2 * np.pi * 1.2 * t)
    ind = indicators.corner_indicators(truth, body, wheel, "fl")
    assert ind["vrel_10hz_rms_mps"] == pytest.approx(a / np.sqrt(2), rel=0.01)
    assert ind["zu_zs_rms_m"] == pytest.approx(a / (2 * np.pi * 10 * np.sqrt(2)), rel=1e-3)
    assert ind["au_as_ratio"] == pytest.approx(10.0, rel=1e-3)


def test_stop_clearance_from_load_and_spring() -> None:
    from tools.evaluation.metrics import stop_clearance_mm

    # design load: the full 27 mm free travel; 700 kg on the 566 kg / 28 N/mm front:
    # 134 kg * 9.80665 / 28 N/mm = 46.93 mm of sag, so it rests 19.93 mm into the bumper
    assert stop_clearance_mm({"load_front_kg": None}, "FL") == 27.0
    assert stop_clearance_mm({"load_front_kg": 700.0, "spring_scale_front": 1.0}, "FR") \
        == -19.93
    # rear: 480 kg / 26 N/mm design, 530 kg on a 5 % stiffer spring: 50*9.80665/27.3 = 17.96
    assert stop_clearance_mm({"load_rear_kg": 530.0, "spring_scale_rear": 1.05}, "RL") == 9.04
