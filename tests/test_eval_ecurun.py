"""The evaluation feeds the ECU what the live node would: compare with real frames through
the replay engine's copy of the live node, and check runs repeat whatever the job count."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from plant.scenario import Scenario
from plant.sim import run
from tools.evaluation import campaign, metrics
from tools.evaluation.ecurun import run_ecu, run_ecu_frames


def test_direct_feed_equals_frames_through_the_live_node() -> None:
    # A varying speed (so the speed hand-over matters) and worn corners (so DTCs move).
    result = run(Scenario(road_class="C", speed_profile="ramp:30:90:20", duration_s=30.0,
                          sensor="mems", health=(0.6, 1.0, 1.0, 0.7), seed=3))
    direct = run_ecu(result)
    framed = run_ecu_frames(result)
    assert direct.tick.shape == (300,)
    for name in ("tick", "state", "health_q15", "confidence_halfpct", "damper_dtc_status",
                 "sensor_dtc_confirmed", "load_dtc_confirmed", "amber_lamp_final"):
        assert np.array_equal(getattr(direct, name), getattr(framed, name)), name
    assert (direct.state[-1] > 0).all()  # the estimator got past INIT: the test saw data


def test_sensor_dtcs_reach_the_trace_on_every_path() -> None:
    # Body RR mounted upside down: it reads -1 g at rest, so its static-level test fails
    # (two 2048-sample windows, about 20 s); the other corners stay clean.
    result = run(Scenario(road_class="B", speed_kph=60.0, duration_s=30.0, sensor="mems",
                          seed=4))
    result.body_raw["rr"] = (-result.body_raw["rr"].astype(np.int32)).clip(
        -32768, 32767).astype(result.body_raw["rr"].dtype)
    expect = [False, False, False, True]
    for trace in (run_ecu(result), run_ecu(result, batch=True), run_ecu_frames(result)):
        assert trace.sensor_dtc_confirmed is not None
        assert trace.sensor_dtc_confirmed.tolist() == expect
        assert trace.amber_lamp_final is True  # a sensor fault requests the lamp
    m = metrics.run_metrics(run_ecu(result, batch=True), result.speed_kph, (1.0,) * 4)
    assert [c["sensor_dtc"] for c in m["corners"]] == expect
    healthy = {"run_id": "r", "metrics": m}
    worn = {"run_id": "w", "metrics": {**m, "corners": [{**m["corners"][0],
                                                         "health_true": 0.7}]}}
    assert metrics.false_lamps([healthy, worn]) == {"healthy_cars": 1, "lamp_on": 1,
                                                    "runs": ["r"]}
    rows = metrics.corner_rows([{"run_id": "r", "spec": {"road_class": "B",
                                                         "speed_profile": "60", "tag": "mc",
                                                         "model": "full"}, "metrics": m}])
    assert metrics.sensor_dtcs(rows) == {"corners": 4, "with_sensor_dtc": 1, "runs": ["r"]}


def test_load_dtcs_reach_the_trace_on_every_path() -> None:
    # 700 kg fronts rest on their bumpstops: their load reads in the stiffened band, so after
    # LEARNING (about 60 s) they show NO_VERDICT_LOAD (never OK), and 30 such windows
    # qualify the load DTC; the design-load rears stay clean. No ride-height sensors: with
    # them the stiffened fronts' 1 s healths are rescaled to their (heavier) ride-height
    # load, spread more, and stay LEARNING until about 80 s.
    result = run(Scenario(road_class="B", speed_kph=60.0, duration_s=100.0, sensor="mems",
                          load_kg=(700.0, 700.0, 480.0, 480.0), seed=2,
                          ride_height_sensors=False))
    for trace in (run_ecu(result), run_ecu(result, batch=True), run_ecu_frames(result)):
        assert trace.load_dtc_confirmed is not None
        assert trace.load_dtc_confirmed.tolist() == [True, True, False, False]
        assert trace.amber_lamp_final is False  # stored, no lamp
    m = metrics.run_metrics(run_ecu(result, batch=True), result.speed_kph, (1.0,) * 4)
    spec = {"road_class": "B", "speed_profile": "60", "tag": "mc", "model": "full",
            "load_front_kg": 700.0, "load_rear_kg": 480.0}
    rows = metrics.corner_rows([{"run_id": "r", "spec": spec, "metrics": m}])
    split = metrics.load_dtcs(rows, (430, 430, 365, 365), (655, 655, 555, 555))
    assert split == {"inside the calibrated range": {"corners": 2, "with_load_dtc": 0},
                     "outside it": {"corners": 2, "with_load_dtc": 2}}


def test_perturbation_clips_offsets_and_is_seeded() -> None:
    raw = np.array([0, 2048, 20000, -20000, 32767], dtype=np.int16)
    rng = np.random.default_rng(1)
    out = campaign.perturb_counts(raw, 0.0, 10.0, 8.0, rng)
    assert out.tolist() == [10, 2058, 16384, -16384, 16384]
    a = campaign.perturb_counts(raw, 3.0, 0.0, 16.0, np.random.default_rng(5))
    b = campaign.perturb_counts(raw, 3.0, 0.0, 16.0, np.random.default_rng(5))
    assert np.array_equal(a, b) and not np.array_equal(a, raw)
    assert campaign.perturb_counts(np.array([32767, -32768], dtype=np.int16), 0.0, 50.0, 16.0,
                                   rng).tolist() == [32767, -32718]


def test_campaign_repeats_bit_for_bit_across_job_counts() -> None:
    specs = [replace(s, duration_s=15.0, start_offset_s=min(s.start_offset_s, 5.0))
             for s in campaign.suite_runs("quick")[:2]]
    one = campaign.run_campaign(specs, "quick", jobs=1, progress=False)
    two = campaign.run_campaign(specs, "quick", jobs=2, progress=False)
    strip = [{k: v for k, v in r.items() if k != "wall_s"} for r in one]
    assert strip == [{k: v for k, v in r.items() if k != "wall_s"} for r in two]
    assert [r["run_id"] for r in one] == [s.run_id for s in specs]


def test_suites_are_deterministic_and_cover_the_grid() -> None:
    full = campaign.suite_runs("full")
    assert full == campaign.suite_runs("full")
    assert {s.road_class for s in full} >= set("ABCDE")
    assert {s.tag for s in full} >= {"stop-and-go", "potholes", "motorway", "heavy-rough"}
    assert {s.model for s in full} == {"full", "quarter"}
    levels = {h for s in full for h in s.health}
    assert levels == set(campaign.HEALTH_LEVELS)
    assert any(s.start_offset_s > 0 for s in full)
    assert any(s.speed_profile.startswith("ramp") for s in full)
    assert any(s.range_g < 16 for s in full)
    assert len({s.seed for s in full}) == len(full)
    for s in full[:5] + full[-8:]:
        s.scenario()  # every spec builds a valid plant scenario
