"""`shockbench simulate`: files, columns, raw round trip, and one-line errors (exit 2)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import welch

from dbc import ACCEL_LSB_MPS2
from plant import csvio
from plant.params import FRONT_CORNER, REAR_CORNER, TopMountParams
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
                      "body_rl,wheel_rl,body_rr,wheel_rr,ride_fl,ride_fr,ride_rl,ride_rr")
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
    assert out.read_text().splitlines()[0] == "time_s,speed_kph,body_fl,wheel_fl,ride_fl"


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
    (["--tyre-scale", "0"], "tyre scale"),
    (["--spring-scale", "F=abc"], "spring scale"),
    (["--spring-scale", "X=1.1"], "spring scale"),
    (["--topmount-n-per-mm", "-5"], "top-mount"),
    (["--topmount-scale", "nan"], "top-mount scale"),
    (["--pothole", "10:0.05"], "pothole"),
    (["--pothole", "10:-0.05:0.5"], "pothole depth"),
    (["--pothole", "10:0.05:0.5:middle"], "side"),
    (["--bump", "5:0.1:0.5:left"], "bump"),
    (["--bump", "5:x:0.5"], "bump"),
    (["--skip-s", "0.1"], "skip"),
    (["--skip-s", "0.0025"], "skip"),
    (["--range-g", "20"], "range"),
    (["--extra-noise-counts", "-1"], "noise"),
    (["--extra-bias-counts", "inf"], "bias"),
])
def test_bad_arguments_give_one_line_and_exit_2(tmp_path: Path, capsys, args, word) -> None:
    rc = main(["simulate", *args, "--duration-s", "0.1", "--csv", str(tmp_path / "x.csv")])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert len(err.splitlines()) == 1 and word in err and "Traceback" not in err
    assert not (tmp_path / "x.csv").exists()


def test_nothing_to_write_is_an_error(capsys) -> None:
    assert main(["simulate", "--duration-s", "0.1"]) == 2
    assert "nothing to write" in capsys.readouterr().err


def _wheel_hop_hz(ms_kg: float, mus_kg: float, ks: float, kt: float) -> float:
    """Higher undamped eigenfrequency of the two-mass quarter car."""
    k = np.array([[ks, -ks], [-ks, ks + kt]])
    lam = np.linalg.eigvals(np.linalg.solve(np.diag([ms_kg, mus_kg]), k)).real
    return float(np.sqrt(lam.max()) / (2 * np.pi))


@pytest.mark.parametrize("tyre_scale", [1.0, 2.0])
def test_tyre_scale_moves_the_wheel_hop_peak(tmp_path: Path, tyre_scale: float) -> None:
    out = tmp_path / "q.csv"
    assert main(["simulate", "--road", "C", "--duration-s", "30", "--seed", "1",
                 "--model", "quarter", "--corners", "fl", "--damper-linear", "600",
                 "--no-bumpstop", "--no-topmount", "--friction-n", "0", "--sensor", "ideal",
                 "--tyre-scale", str(tyre_scale), "--csv", str(out)]) == 0
    f, psd = welch(csvio.read_sensor_csv(out)["wheel_fl"], fs=200, nperseg=1024)
    band = (f > 4) & (f < 40)
    peak_hz = f[band][np.argmax(psd[band])]
    expected = _wheel_hop_hz(FRONT_CORNER.ms_kg, FRONT_CORNER.mus_kg, FRONT_CORNER.ks_n_per_m,
                             FRONT_CORNER.kt_n_per_m * tyre_scale)
    assert abs(peak_hz - expected) < 2 * (f[1] - f[0])  # within two PSD bins (0.4 Hz)


def test_stiffness_and_road_events_reach_plant_and_sidecar(tmp_path: Path) -> None:
    truth = tmp_path / "t.csv"
    # Flat road at 10 m/s for 3 s: the rear axle passes x = 10 m at 1 s, x = 20 m at 2 s.
    rc = main(["simulate", "--road", "flat", "--speed-kph", "36", "--duration-s", "3",
               "--sensor", "ideal", "--tyre-scale", "1.1", "--spring-scale", "F=1.05,R=0.95",
               "--topmount-n-per-mm", "1500", "--pothole", "10:0.05:0.5:left",
               "--bump", "20:0.06:0.8", "--csv", str(tmp_path / "o.csv"),
               "--truth", str(truth)])
    assert rc == 0
    sc = json.loads((tmp_path / "t.csv.json").read_text())["scenario"]
    assert sc["front"]["kt_n_per_m"] == pytest.approx(1.1 * 160_000)
    assert sc["rear"]["kt_n_per_m"] == pytest.approx(1.1 * 160_000)
    assert sc["front"]["ks_n_per_m"] == pytest.approx(1.05 * FRONT_CORNER.ks_n_per_m)
    assert sc["rear"]["ks_n_per_m"] == pytest.approx(0.95 * REAR_CORNER.ks_n_per_m)
    assert sc["topmount_params"]["k_n_per_m"] == 1_500_000.0
    assert sc["events"] == [
        {"kind": "pothole", "x_m": 10.0, "size_m": 0.05, "length_m": 0.5, "side": "left"},
        {"kind": "bump", "x_m": 20.0, "size_m": 0.06, "length_m": 0.8, "side": "both"}]
    t = np.genfromtxt(truth, delimiter=",", names=True)
    # The raised-cosine events as the wheels see them (5 cm per sample: >= 97 % of the peak).
    for c in ("fl", "rl"):
        assert -0.05 <= t[f"road_{c}_m"].min() < -0.97 * 0.05
        assert 0.97 * 0.06 < t[f"road_{c}_m"].max() <= 0.06
    for c in ("fr", "rr"):
        assert t[f"road_{c}_m"].min() == 0.0
    rear = t["time_s"][np.argmin(t["road_rl_m"])]
    assert rear == pytest.approx(1.0, abs=0.01)
    # The stiffer top mount and springs change the motion vs the default car.
    ref = run(Scenario(road_class="flat", speed_kph=36, duration_s=3, sensor="ideal",
                       events=()))
    assert not np.array_equal(ref.truth["zs_fl_m"], t["zs_fl_m"])


def test_skip_and_extra_sensor_errors(tmp_path: Path) -> None:
    base = ["simulate", "--road", "D", "--speed-kph", "80", "--duration-s", "3", "--seed", "4",
            "--sensor", "ideal", "--bump", "30:0.1:0.5"]
    full, cut, noisy = (tmp_path / f"{n}.csv" for n in ("full", "cut", "noisy"))
    assert main([*base, "--csv", str(full)]) == 0
    assert main([*base, "--skip-s", "1", "--range-g", "2", "--csv", str(cut),
                 "--truth", str(tmp_path / "t.csv")]) == 0
    assert main([*base, "--extra-noise-counts", "20", "--extra-bias-counts", "100",
                 "--csv", str(noisy)]) == 0
    a, b, n = (csvio.read_sensor_csv(p) for p in (full, cut, noisy))
    assert b["time_s"].size == 400 and b["time_s"][0] == 0.0
    full_count = 2 * 2048
    for c in ("fl", "rr"):
        for where in ("body", "wheel"):
            ref = a[f"{where}_{c}_raw"][200:]
            np.testing.assert_array_equal(b[f"{where}_{c}_raw"], np.clip(ref, -full_count,
                                                                         full_count))
            err = n[f"{where}_{c}_raw"].astype(float) - a[f"{where}_{c}_raw"]
            assert abs(err.mean()) <= 100 + 3 and err.std() == pytest.approx(20, rel=0.1)
    assert np.abs(a["wheel_fl_raw"]).max() > full_count  # the clip really acted
    errors = json.loads((tmp_path / "t.csv.json").read_text())["output_errors"]
    assert errors == {"skip_s": 1.0, "noise_counts": 0.0, "bias_counts": 0.0, "range_g": 2.0,
                      "seed": 4}


def test_topmount_scale_matches_n_per_mm(tmp_path: Path) -> None:
    from tools import cmd_simulate
    from tools.cli import build_parser

    parse = build_parser().parse_args
    a = cmd_simulate.scenario_from_args(parse(["simulate", "--topmount-scale", "0.5"]))
    b = cmd_simulate.scenario_from_args(parse(["simulate", "--topmount-n-per-mm", "1000"]))
    assert a.topmount_params == b.topmount_params != TopMountParams()


def test_unknown_log_suffix_is_an_error(tmp_path: Path, capsys) -> None:
    rc = main(["simulate", "--duration-s", "0.1", "--log", str(tmp_path / "x.weird")])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert len(err.splitlines()) == 1 and '".weird"' in err and "Traceback" not in err
