"""`shockbench import-csv` on a measurement file in its own layout (semicolons, decimal
commas, its own column names and units, an axis pointing down, other channels): the log it
gives is frame for frame the log of the same data written in the simulate format, which
tests/test_import_csv.py proves against the plant's own frames."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tools import cli
from tools.replay import read_log

G = 9.80665


def _data(n: int = 1000, rate_hz: float = 500.0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(7)
    t = np.arange(n) / rate_hz
    return {"time_s": t, "speed_kph": np.linspace(36.0, 72.0, n),
            "body_fl": G + 0.8 * np.sin(2 * np.pi * 1.3 * t) + 0.05 * rng.standard_normal(n),
            "wheel_fl": G + 9.0 * np.sin(2 * np.pi * 11.0 * t) + 0.5 * rng.standard_normal(n),
            "ride_fl": 3.0 * np.sin(2 * np.pi * 1.3 * t)}


def _canonical(path: Path, d: dict[str, np.ndarray]) -> Path:
    names = list(d)
    rows = np.column_stack([d[k] for k in names])
    np.savetxt(path, rows, fmt="%.9f", delimiter=",", header=",".join(names), comments="")
    return path


def _foreign(path: Path, d: dict[str, np.ndarray]) -> Path:
    """The same data as a measurement system might export it: ';' and decimal commas,
    quoted headers with units, a byte-order mark, ms, m/s, g, the accelerometer axes
    pointing down, and channels the ECU does not use."""
    cols = {"Zeit [ms]": d["time_s"] * 1e3, "Temp [C]": np.full_like(d["time_s"], 21.5),
            "v_Fzg [m/s]": d["speed_kph"] / 3.6, "AccZ Body FL [g]": -d["body_fl"] / G,
            "AccZ Wheel FL [g]": -d["wheel_fl"] / G, "Travel FL [mm]": d["ride_fl"],
            "Steer [deg]": np.zeros_like(d["time_s"])}
    names = [*cols]
    names[-1] = "Temp [C]"  # two channels of one name: harmless while neither is mapped
    lines = [";".join(f'"{k}"' for k in names)]
    for row in np.column_stack(list(cols.values())):
        lines.append(";".join(f"{x:.12g}".replace(".", ",") for x in row))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8-sig")  # with a BOM, as Excel
    return path


FOREIGN_COLUMNS = {"time_s": "Zeit [ms]", "speed_kph": "v_Fzg [m/s]",
                   "body_fl": "-AccZ Body FL [g]", "wheel_fl": "-AccZ Wheel FL [g]",
                   "ride_fl": "Travel FL [mm]"}


def _args(columns: dict[str, str] | None = None, delimiter: str = ";") -> list[str]:
    out = ["--delimiter", delimiter, "--decimal-comma", "--time-unit", "ms",
           "--speed-unit", "mps", "--accel-unit", "g"]
    for name, header in {**FOREIGN_COLUMNS, **(columns or {})}.items():
        out += ["--column", f"{name}={header}"]
    return out


FOREIGN_ARGS = _args()


def _frames(log: Path) -> list[tuple[int, bytes]]:
    return [(m.arbitration_id, bytes(m.data)) for m in read_log(log)]


def test_a_foreign_layout_gives_the_frames_of_the_same_data_in_the_simulate_format(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    d = _data()
    ref = tmp_path / "ref.log"
    assert cli.main(["import-csv", str(_canonical(tmp_path / "ref.csv", d)), "-o", str(ref)]) == 0
    capsys.readouterr()
    out = tmp_path / "foreign.log"
    assert cli.main(["import-csv", str(_foreign(tmp_path / "foreign.csv", d)), "-o", str(out),
                     *FOREIGN_ARGS]) == 0
    summary = capsys.readouterr().out
    assert "ignored columns: Temp [C], Temp [C]" in summary
    ref_frames, frames = _frames(ref), _frames(out)
    assert len(frames) == len(ref_frames) > 600  # 2 s: 400 ACCEL_FL, 100 RIDE_HEIGHT, ...
    assert frames == ref_frames


def test_an_axis_pointing_down_is_refused_with_the_negation_to_use(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src = _foreign(tmp_path / "foreign.csv", _data())
    args = _args({"body_fl": "AccZ Body FL [g]"})  # the '-' forgotten
    assert cli.main(["import-csv", str(src), "-o", str(tmp_path / "o.log"), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert "body_fl ('AccZ Body FL [g]')" in err and "points down" in err
    assert "--column body_fl=-AccZ Body FL [g]" in err and "\n" not in err
    assert not (tmp_path / "o.log").exists()


@pytest.mark.parametrize("args, text", [
    (_args({"wheel_fl": "AccZ Rad FL"}), "no column 'AccZ Rad FL' (mapped to wheel_fl)"),
    (_args({"body_xx": "Temp [C]"}), "unknown column(s) body_xx to map"),
    ([*FOREIGN_ARGS, "--column", "speed_kph"], "expected NAME=HEADER"),
    (_args(delimiter=","), "not ',' with a decimal comma"),
    (_args({"body_fl": "Travel FL [mm]"}), "'Travel FL [mm]' is mapped twice"),
    (_args({"body_fl": "Temp [C]"}), "'Temp [C]' (mapped to body_fl) appears twice"),
])
def test_a_layout_that_does_not_fit_the_file_is_a_one_line_error(
        args: list[str], text: str, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    src = _foreign(tmp_path / "foreign.csv", _data(n=200))
    assert cli.main(["import-csv", str(src), "-o", str(tmp_path / "o.log"), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert text in err and "\n" not in err and "Traceback" not in err


def test_a_cut_line_in_a_mapped_file_is_named(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    src = _foreign(tmp_path / "foreign.csv", _data(n=200))
    lines = src.read_text().splitlines()
    lines[50] = ";".join(lines[50].split(";")[:4])  # file line 51 cut after 4 of 7 fields
    src.write_text("\n".join(lines) + "\n")
    assert cli.main(["import-csv", str(src), "-o", str(tmp_path / "o.log"), *FOREIGN_ARGS]) == 2
    assert "line 51: 4 fields, the header has 7" in capsys.readouterr().err


def test_gravity_removed_data_is_refused_then_restored_by_add_gravity(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    d = _data()
    ref = tmp_path / "ref.log"
    assert cli.main(["import-csv", str(_canonical(tmp_path / "ref.csv", d)), "-o", str(ref)]) == 0
    free = {**d, "body_fl": d["body_fl"] - G, "wheel_fl": d["wheel_fl"] - G}
    src = _canonical(tmp_path / "free.csv", free)
    out = tmp_path / "free.log"
    assert cli.main(["import-csv", str(src), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "column body_fl" in err and "gravity had been removed" in err
    assert "--add-gravity" in err and "\n" not in err and not out.exists()
    assert cli.main(["import-csv", str(src), "-o", str(out), "--add-gravity"]) == 0
    assert _frames(out) == _frames(ref)

