"""CSV output of a SimResult: the sensor CSV, the truth CSV and its JSON parameter sidecar."""

from __future__ import annotations

import json
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from dbc import ACCEL_LSB_MPS2
from plant.ride_height import RIDE_LSB_MM

# 6 decimals of m/s^2 is 1e-6, far below half an LSB (2.4e-3): raw = round(value / LSB).
ACCEL_FMT = "%.6f"
RIDE_FMT = "%.2f"  # 2 decimals of mm give raw = round(mm / RIDE_LSB_MM) exactly


def sensor_columns(corners: tuple[str, ...], ride: tuple[str, ...] = ()) -> list[str]:
    cols = ["time_s", "speed_kph"]
    for c in corners:
        cols += [f"body_{c}", f"wheel_{c}"]
    return cols + [f"ride_{c}" for c in ride]


def write_sensor_csv(result: Any, path: str | PathLike[str]) -> Path:
    """time_s,speed_kph,body_fl,wheel_fl,...[,ride_fl,...] (accelerometer readings in m/s^2,
    ride heights in mm where the result has them, 200 Hz)."""
    cols = [result.time_s, result.speed_kph]
    fmts = ["%.3f", "%.4f"]
    for c in result.corners:
        cols += [result.body_raw[c] * ACCEL_LSB_MPS2, result.wheel_raw[c] * ACCEL_LSB_MPS2]
        fmts += [ACCEL_FMT, ACCEL_FMT]
    ride_raw = getattr(result, "ride_raw", None) or {}
    ride = tuple(c for c in result.corners if c in ride_raw)
    for c in ride:
        cols.append(np.asarray(ride_raw[c]) * RIDE_LSB_MM)
        fmts.append(RIDE_FMT)
    out = Path(path)
    np.savetxt(out, np.column_stack(cols), fmt=fmts, delimiter=",",
               header=",".join(sensor_columns(result.corners, ride)), comments="")
    return out


def read_sensor_csv(path: str | PathLike[str]) -> dict[str, np.ndarray]:
    """Columns of a sensor CSV; accelerometer columns also as raw counts under '<name>_raw'."""
    data = np.genfromtxt(path, delimiter=",", names=True)
    out: dict[str, np.ndarray] = {n: np.atleast_1d(data[n]) for n in data.dtype.names or ()}
    for name in list(out):
        if name.startswith(("body_", "wheel_")):
            out[f"{name}_raw"] = np.round(out[name] / ACCEL_LSB_MPS2).astype(np.int16)
        elif name.startswith("ride_"):
            out[f"{name}_raw"] = np.round(out[name] / RIDE_LSB_MM).astype(np.int16)
    return out


def sidecar_path(truth_path: str | PathLike[str]) -> Path:
    p = Path(truth_path)
    return p.with_name(p.name + ".json")


def write_truth_csv(result: Any, path: str | PathLike[str]) -> tuple[Path, Path]:
    """time_s and every truth series (%.9g), plus TRUTH.csv.json with every parameter."""
    names = list(result.truth)
    out = Path(path)
    np.savetxt(out, np.column_stack([result.time_s] + [result.truth[n] for n in names]),
               fmt=["%.3f"] + ["%.9g"] * len(names), delimiter=",",
               header=",".join(["time_s"] + names), comments="")
    side = sidecar_path(out)
    side.write_text(json.dumps(result.params, indent=2, sort_keys=True) + "\n")
    return out, side
