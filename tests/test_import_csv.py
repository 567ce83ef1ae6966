"""`shockbench import-csv`: validation errors, resampling accuracy, anti-aliasing, clipping,
and the resulting log replaying like any other."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from dbc import ACCEL_LSB_MPS2, STANDARD_GRAVITY_MPS2, codec
from plant.csvio import write_sensor_csv
from plant.frames import iter_frames
from tools import cli
from tools.replay import read_log, replay_file

HEADER = "time_s,speed_kph,body_fl,wheel_fl"


def synthetic(n: int, seed: int = 4) -> SimpleNamespace:
    rng = np.random.default_rng(seed)
    corners = ("fl", "fr", "rl", "rr")
    return SimpleNamespace(
        time_s=np.arange(n) / 200.0, speed_kph=np.linspace(30.0, 90.0, n), corners=corners,
        body_raw={c: (2048 + rng.integers(-400, 400, n)).astype(np.int16) for c in corners},
        wheel_raw={c: (2048 + rng.integers(-5000, 5000, n)).astype(np.int16) for c in corners},
    )


def write_csv(path: Path, rate_hz: float, seconds: float, body, wheel,
              speed_kph: float = 60.0) -> Path:
    t = np.arange(int(round(seconds * rate_hz))) / rate_hz
    rows = np.column_stack([t, np.full_like(t, speed_kph), body(t), wheel(t)])
    np.savetxt(path, rows, fmt=["%.6f", "%.4f", "%.6f", "%.6f"], delimiter=",",
               header=HEADER, comments="")
    return path


def body_counts(log: Path, name: str = "ACCEL_FL", signal: str = "BODY_ACCEL") -> np.ndarray:
    msg_id = codec.message(name).frame_id
    return np.array([codec.decode(m).signals[signal] for m in read_log(log)
                     if m.arbitration_id == msg_id])


def test_a_csv_with_ride_heights_gives_exactly_the_plants_frames(tmp_path: Path) -> None:
    """ride_<c> columns (mm) become the RIDE_HEIGHT frames the plant would send."""
    result = synthetic(300)
    rng = np.random.default_rng(9)
    result.ride_raw = {c: rng.integers(-600, 600, 300).astype(np.int16) for c in result.corners}
    csv_path = write_sensor_csv(result, tmp_path / "sim.csv")
    assert "ride_fl" in csv_path.read_text().splitlines()[0]
    out = tmp_path / "imported.log"
    assert cli.main(["import-csv", str(csv_path), "-o", str(out)]) == 0
    got = list(read_log(out))
    want = list(iter_frames(result))
    ride_id = codec.message("RIDE_HEIGHT").frame_id
    assert sum(m.arbitration_id == ride_id for m in want) == 75  # every 4th of 300 ticks
    assert [(m.arbitration_id, bytes(m.data)) for m in got[:-1]] == \
        [(m.arbitration_id, bytes(m.data)) for m in want]


def test_ride_heights_beyond_the_field_are_clipped_and_counted(tmp_path: Path) -> None:
    from tools.csv_import import read_measured_csv, to_bus_samples

    t = np.arange(400) / 200.0
    ride = np.where(np.arange(400) < 10, 150.0, -3.0)  # 150 mm: beyond +102.35 mm
    rows = np.column_stack([t, np.full_like(t, 60.0), np.full_like(t, 9.81),
                            np.full_like(t, 9.81), ride])
    path = tmp_path / "r.csv"
    np.savetxt(path, rows, fmt="%.6f", delimiter=",", header=HEADER + ",ride_fl",
               comments="")
    s = to_bus_samples(read_measured_csv(path))
    assert s.clipped == {"ride_fl": 10}
    assert s.ride_raw["fl"][0] == 2047 and s.ride_raw["fl"][-1] == -60


def test_a_ride_column_without_its_accelerometers_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / "r.csv"
    path.write_text(HEADER + ",ride_fr\n0,60,9.81,9.81,1.0\n0.005,60,9.81,9.81,1.0\n")
    assert cli.main(["import-csv", str(path), "-o", str(tmp_path / "x.log")]) != 0


def test_200hz_csv_gives_exactly_the_plants_frames(tmp_path: Path) -> None:
    result = synthetic(300)
    csv_path = write_sensor_csv(result, tmp_path / "sim.csv")
    out = tmp_path / "imported.log"
    assert cli.main(["import-csv", str(csv_path), "-o", str(out)]) == 0
    got = list(read_log(out))
    want = list(iter_frames(result))
    assert [(m.arbitration_id, bytes(m.data)) for m in got[:-1]] == \
        [(m.arbitration_id, bytes(m.data)) for m in want]
    assert codec.decode(got[-1]).name == "OPERATION_CYCLE"
    assert codec.decode(got[-1]).signals["IGNITION"] == 0
    # and the ECU replays it like any other log
    replayed = replay_file(out)
    assert replayed.frames_used == len(got) and replayed.e2e_errors == 0
    assert set(replayed.corners) == {"FL", "FR", "RL", "RR"}


@pytest.mark.parametrize("rate_hz", [1000.0, 1000.0 / 3.0, 512.0])
def test_sine_resamples_to_the_analytic_values(rate_hz: float, tmp_path: Path) -> None:
    g = STANDARD_GRAVITY_MPS2

    def body(t):
        return g + 3.0 * np.sin(2 * np.pi * 5.0 * t)

    def wheel(t):
        return g + 20.0 * np.sin(2 * np.pi * 12.0 * t + 0.3)

    src = write_csv(tmp_path / "in.csv", rate_hz, 4.0, body, wheel)
    out = tmp_path / "out.log"
    assert cli.main(["import-csv", str(src), "-o", str(out)]) == 0
    counts = body_counts(out)
    wheel_counts = body_counts(out, signal="WHEEL_ACCEL")
    t = np.arange(len(counts)) / 200.0
    last_s = (int(round(4.0 * rate_hz)) - 1) / rate_hz
    assert len(counts) == int(last_s * 200) + 1  # every 5 ms tick up to the last CSV row
    inner = slice(40, -40)  # the filter's start-up at both ends
    # the pass band (< 80 Hz) is kept within a few LSB (1 LSB = 4.8 mm/s^2)
    assert np.max(np.abs(counts - np.rint(body(t) / ACCEL_LSB_MPS2))[inner]) <= 2
    assert np.max(np.abs(wheel_counts - np.rint(wheel(t) / ACCEL_LSB_MPS2))[inner]) <= 4


def test_tone_above_the_bus_nyquist_is_filtered_not_aliased(tmp_path: Path) -> None:
    g = STANDARD_GRAVITY_MPS2
    amp, f_tone = 10.0, 170.0  # at 200 Hz this would alias to |170 - 200| = 30 Hz

    def tone(t):
        return g + amp * np.sin(2 * np.pi * f_tone * t)

    src = write_csv(tmp_path / "in.csv", 1000.0, 3.0, tone, tone)
    out = tmp_path / "out.log"
    assert cli.main(["import-csv", str(src), "-o", str(out)]) == 0
    residual = body_counts(out)[40:-40] * ACCEL_LSB_MPS2 - g
    naive = tone(np.arange(600) / 200.0)[40:-40] - g  # plain decimation: full-size alias
    assert np.sqrt(np.mean(naive ** 2)) > 0.5 * amp
    assert np.sqrt(np.mean(residual ** 2)) < 1e-3 * amp  # >= 60 dB down


def test_100hz_csv_is_interpolated_to_200hz(tmp_path: Path) -> None:
    g = STANDARD_GRAVITY_MPS2

    def body(t):
        return g + 2.0 * np.sin(2 * np.pi * 3.0 * t)

    src = write_csv(tmp_path / "in.csv", 100.0, 4.0, body, body)
    out = tmp_path / "out.log"
    assert cli.main(["import-csv", str(src), "-o", str(out)]) == 0
    counts = body_counts(out)
    t = np.arange(len(counts)) / 200.0
    assert len(counts) == 799
    assert np.max(np.abs(counts - np.rint(body(t) / ACCEL_LSB_MPS2))[40:-40]) <= 2


def test_values_beyond_sensor_range_are_clipped_and_counted(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    full_scale = 32767 * ACCEL_LSB_MPS2

    def body(t):
        return np.where((t > 0.5) & (t < 0.55), 2.0 * full_scale, STANDARD_GRAVITY_MPS2)

    src = write_csv(tmp_path / "in.csv", 200.0, 1.0, body, body)
    out = tmp_path / "out.log"
    assert cli.main(["import-csv", str(src), "-o", str(out)]) == 0
    counts = body_counts(out)
    expected_clipped = int(np.count_nonzero(body(np.arange(200) / 200.0) > full_scale))
    assert np.count_nonzero(counts == 32767) == expected_clipped > 0
    assert f"body_fl {expected_clipped}" in capsys.readouterr().out


GOOD_ROWS = [f"{k * 0.005:.3f},60.0,9.8,9.8" for k in range(40)]


def bad_csv(kind: str) -> tuple[str, list[str]]:
    rows = list(GOOD_ROWS)
    if kind == "unknown":
        return HEADER + ",body_xx\n" + "\n".join(r + ",1" for r in rows), \
            ["line 1", "column 5", "body_xx"]
    if kind == "missing_wheel":
        return "time_s,speed_kph,body_fl\n" + "\n".join(r.rsplit(",", 1)[0] for r in rows), \
            ["line 1", "wheel_fl"]
    if kind == "missing_speed":
        return "time_s,body_fl,wheel_fl\n" + "\n".join(
            r.split(",", 2)[0] + "," + r.split(",", 2)[2] for r in rows), ["line 1", "speed_kph"]
    if kind == "text":
        rows[7] = "0.035,60.0,abc,9.8"
        return HEADER + "\n" + "\n".join(rows), ["line 9", "column body_fl", "abc"]
    if kind == "nan":
        rows[12] = "0.060,60.0,9.8,nan"
        return HEADER + "\n" + "\n".join(rows), ["line 14", "column wheel_fl", "nan"]
    if kind == "fields":
        rows[3] = "0.015,60.0,9.8"
        return HEADER + "\n" + "\n".join(rows), ["line 5", "3 fields"]
    if kind == "time_back":
        rows[20] = "0.095,60.0,9.8,9.8"
        return HEADER + "\n" + "\n".join(rows), ["line 22", "time_s", "does not increase"]
    if kind == "uneven":
        del rows[25]
        return HEADER + "\n" + "\n".join(rows), ["column time_s", "uneven sampling"]
    if kind == "slow":
        rows = [f"{k * 0.02:.3f},60.0,9.8,9.8" for k in range(40)]
        return HEADER + "\n" + "\n".join(rows), ["50 Hz", "below 100 Hz", "time_s"]
    raise AssertionError(kind)


@pytest.mark.parametrize("kind", ["unknown", "missing_wheel", "missing_speed", "text", "nan",
                                  "fields", "time_back", "uneven", "slow"])
def test_bad_csv_is_a_one_line_error(kind: str, tmp_path: Path,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    text, fragments = bad_csv(kind)
    src = tmp_path / "bad.csv"
    src.write_text(text + "\n")
    out = tmp_path / "out.log"
    assert cli.main(["import-csv", str(src), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err
    for fragment in fragments:
        assert fragment in err, (fragment, err)
    assert not out.exists()


def test_uneven_sampling_names_the_first_off_grid_line(tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    rows = [f"{k * 0.005:.3f},60.0,9.8,9.8" for k in range(400)]
    rows[200] = "1.0035,60.0,9.8,9.8"  # 3.5 ms late: 70 % of a 5 ms period
    src = tmp_path / "jitter.csv"
    src.write_text(HEADER + "\n" + "\n".join(rows) + "\n")
    assert cli.main(["import-csv", str(src), "-o", str(tmp_path / "o.log")]) == 2
    assert "line 202" in capsys.readouterr().err
    rows[200] = "1.0005,60.0,9.8,9.8"  # 0.5 ms: 10 %, inside the tolerance
    src.write_text(HEADER + "\n" + "\n".join(rows) + "\n")
    assert cli.main(["import-csv", str(src), "-o", str(tmp_path / "o.log")]) == 0
