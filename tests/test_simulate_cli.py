"""`shockbench simulate`: files, columns, raw round trip, and one-line errors (exit 2)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from dbc import ACCEL_LSB_MPS2
from plant import csvio
from plant.scenario import Scenario
from plant.sim import run
from tools.cli import main


def test_simulate_writes_sensor_truth_and_sidecar(tmp_path: Path) -> None:
    out, truth = tmp_path / "out.csv", tmp_path / "truth.csv"
    rc = main(["simulate", "--road", "C", "--speed-kph", "70", "--duration-s", "2",
               "--health", "FL=0.7,RR=0.8", "--seed", "3", "--csv", str(out),
               "--truth", str(truth)])
    assert rc == 0
    header = out.read_text().splitlines()[0]
    assert header == ("time_s,speed_kph,body_fl,wheel_fl,body_fr,wheel_fr,"
                      "body_rl,wheel_rl,body_rr,wheel_rr")
    data = csvio.read_sensor_csv(out)
    assert data["time_s"].size == 400
    np.testing.assert_allclose(np.diff(data["time_s"]), 0.005, atol=1e-9)
    # Raw counts survive the CSV exactly: compare with the same run in Python.
    ref = run(Scenario(road_class="C", speed_kph=70, duration_s=2, seed=3,
                       health={"fl": 0.7, "rr": 0.8}, sensor="mems"))
    for c in ("fl", "fr", "rl", "rr"):
        np.testing.assert_array_equal(data[f"body_{c}_raw"], ref.body_raw[c])
        np.testing.assert_array_equal(data[f"wheel_{c}_raw"], ref.wheel_raw[c])
        np.testing.assert_allclose(data[f"body_{c}"], ref.body_raw[c] * ACCEL_LSB_MPS2,
                                   atol=1e-6)
    cols = truth.read_text().splitlines()[0].split(",")
    for name in ("road_fl_m", "zs_rr_m", "zu_fr_m", "damper_force_rl_n",
                 "damper_velocity_fl_mps", "health_rr"):
        assert name in cols
    t = np.genfromtxt(truth, delimiter=",", names=True)
    assert t["health_fl"][0] == 0.7 and t["health_fr"][0] == 1.0
    params = json.loads((tmp_path / "truth.csv.json").read_text())
    assert params["scenario"]["health"] == [0.7, 1.0, 1.0, 0.8]
    assert params["integrator"]["dt_s"] == 0.0005


def test_quarter_single_corner_has_only_its_columns(tmp_path: Path) -> None:
    out = tmp_path / "q.csv"
    rc = main(["simulate", "--road", "B", "--duration-s", "1", "--model", "quarter",
               "--corners", "fl", "--damper-linear", "1500", "--no-bumpstop",
               "--no-topmount", "--friction-n", "0", "--sensor", "mems", "--csv", str(out)])
    assert rc == 0
    assert out.read_text().splitlines()[0] == "time_s,speed_kph,body_fl,wheel_fl"


def test_simulate_log_uses_plant_frames(tmp_path: Path) -> None:
    out, log = tmp_path / "o.csv", tmp_path / "o.log"
    assert main(["simulate", "--duration-s", "0.5", "--csv", str(out), "--log", str(log)]) == 0
    assert log.stat().st_size > 0


@pytest.mark.parametrize("args,word", [
    (["--road", "Z"], "road class"),
    (["--speed-kph", "-5"], "speed"),
    (["--health", "FL=1.5"], "health"),
    (["--health", "XX=0.5"], "corner"),
    (["--corners", "fx"], "corner"),
    (["--model", "half"], "model"),
    (["--load-kg", "FL=abc"], "load"),
    (["--speed-profile", "warp:9"], "speed profile"),
])
def test_bad_arguments_give_one_line_and_exit_2(tmp_path: Path, capsys, args, word) -> None:
    rc = main(["simulate", *args, "--duration-s", "0.1", "--csv", str(tmp_path / "x.csv")])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert len(err.splitlines()) == 1 and word in err and "Traceback" not in err
    assert not (tmp_path / "x.csv").exists()
