"""The campaign's printed command reproduces the run exactly: its simulate argv parses back
to RunSpec.scenario() and output_errors(), and writes the counts the ECU saw."""

from __future__ import annotations

import shlex
from pathlib import Path

import can
import numpy as np
import pytest

from dbc import codec
from plant import csvio
from plant.sim import run
from tools import cmd_simulate
from tools.cli import build_parser, main
from tools.evaluation import campaign

QUICK = {s.run_id: s for s in campaign.suite_runs("quick")}


def _split(command: str) -> tuple[list[str], list[str]]:
    simulate, sep, replay = command.partition(" && ")
    assert sep and "#" not in command and "approximate" not in command
    return shlex.split(simulate), shlex.split(replay)


# quick-000: quarter car, start offset, all sensor errors; quick-001: 8 g range;
# quick-1003: potholes; quick-1007: heavy load, defaults otherwise.
@pytest.mark.parametrize("run_id", ["quick-000", "quick-001", "quick-002", "quick-1003",
                                    "quick-1007"])
def test_printed_command_parses_back_to_the_run(run_id: str) -> None:
    spec = QUICK[run_id]
    simulate, replay = _split(spec.reproduce_command("quick"))
    assert simulate[:2] == ["shockbench", "simulate"]
    assert replay == ["shockbench", "replay", f"{run_id}.log", "--json"]
    args = build_parser().parse_args(simulate[1:])
    assert args.log == f"{run_id}.log" and args.csv is None
    scenario = cmd_simulate.scenario_from_args(args)
    assert scenario == spec.scenario()
    assert cmd_simulate.output_errors_from_args(args, scenario.seed) == spec.output_errors()


def test_quick_suite_covers_what_the_campaign_varies() -> None:
    """The parametrised runs above exercise every option the campaign can emit."""
    words = set()
    for run_id in ("quick-000", "quick-001", "quick-1003"):
        words |= {w for w in _split(QUICK[run_id].reproduce_command("quick"))[0]
                  if w.startswith("--")}
    assert {"--tyre-scale", "--spring-scale", "--topmount-scale", "--pothole", "--skip-s",
            "--extra-noise-counts", "--extra-bias-counts", "--range-g", "--load-kg",
            "--model"} <= words


def test_command_writes_the_counts_the_ecu_sees(tmp_path: Path, monkeypatch) -> None:
    spec = campaign.RunSpec(
        run_id="t-1", seed=77, road_class="C", speed_profile="ramp:40:80:3", duration_s=2.0,
        health=(0.7, 1.0, 0.9, 1.0), load_front_kg=600.0, tyre_scale=1.123,
        spring_scale_front=0.97, spring_scale_rear=1.031, friction_n=80.0,
        topmount_k_scale=0.73, extra_noise_counts=3.3, extra_bias_counts=40.0, range_g=8.0,
        start_offset_s=1.0, potholes=((5.0, 0.05, 0.6), (12.0, 0.03, 0.4)))
    simulate, _ = _split(spec.reproduce_command("quick"))
    monkeypatch.chdir(tmp_path)
    assert main([*simulate[1:], "--csv", "t.csv"]) == 0
    got = csvio.read_sensor_csv(tmp_path / "t.csv")
    want = campaign.ecu_view(spec, run(spec.scenario()))
    # the log the printed replay command reads carries the same counts (python-can's reader)
    accel_fl = [codec.decode(m).signals for m in can.LogReader(tmp_path / "t-1.log")
                if m.arbitration_id == codec.message("ACCEL_FL").frame_id]
    np.testing.assert_array_equal([s["BODY_ACCEL"] for s in accel_fl], want.body_raw["fl"])
    np.testing.assert_array_equal([s["WHEEL_ACCEL"] for s in accel_fl], want.wheel_raw["fl"])
    np.testing.assert_allclose(got["time_s"], want.time_s, atol=1e-9)
    for c in ("fl", "fr", "rl", "rr"):
        np.testing.assert_array_equal(got[f"body_{c}_raw"], want.body_raw[c])
        np.testing.assert_array_equal(got[f"wheel_{c}_raw"], want.wheel_raw[c])
