"""Load and save the ECU calibration (a JSON object of ints, lists of ints)."""

from __future__ import annotations

import json
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

from ecu.core.calibration import Calibration

DEFAULT_CALIBRATION_PATH = Path(__file__).with_name("calibration") / "default.json"


class CalibrationError(ValueError):
    """A calibration file that cannot be used (names the file and the problem)."""


def calibration_from_dict(data: dict[str, Any], source: str = "calibration") -> Calibration:
    names = {f.name for f in fields(Calibration)}
    missing = sorted(names - set(data))
    unknown = sorted(set(data) - names - {"_comment", "_source"})
    if missing:
        raise CalibrationError(f"{source}: missing field(s) {', '.join(missing)}")
    if unknown:
        raise CalibrationError(f"{source}: unknown field(s) {', '.join(unknown)}")
    kwargs: dict[str, Any] = {}
    for name in names:
        v = data[name]
        kwargs[name] = tuple(v) if isinstance(v, list) else v
    try:
        return Calibration(**kwargs)
    except (TypeError, ValueError) as err:
        raise CalibrationError(f"{source}: {err}") from err


def load_calibration(path: str | Path | None = None) -> Calibration:
    """The calibration in ``path`` (default: ecu/calibration/default.json)."""
    p = Path(path) if path is not None else DEFAULT_CALIBRATION_PATH
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError as err:
        raise CalibrationError(f"calibration file {p} not found") from err
    except (OSError, json.JSONDecodeError) as err:
        raise CalibrationError(f"calibration file {p}: {err}") from err
    if not isinstance(data, dict):
        raise CalibrationError(f"calibration file {p}: expected a JSON object")
    return calibration_from_dict(data, str(p))


def calibration_to_json(cal: Calibration, comment: str = "") -> str:
    d: dict[str, Any] = {}
    if comment:
        d["_comment"] = comment
    for k, v in asdict(cal).items():
        d[k] = list(v) if isinstance(v, tuple) else v
    return json.dumps(d, indent=1) + "\n"


def save_calibration(cal: Calibration, path: str | Path, comment: str = "") -> None:
    Path(path).write_text(calibration_to_json(cal, comment), encoding="utf-8")
