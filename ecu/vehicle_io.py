"""Vehicle data for `shockbench calibrate`: the documented defaults as JSON, and overrides
from JSON checked field by field (offline, floats; never imported by ecu/core).

A car other than the thesis's gets its own calibration from its own damper curve, spring
rates and design masses: `shockbench calibrate --vehicle my_car.json -o my_cal.json`,
where my_car.json holds any subset of `VehicleData`'s fields (`shockbench calibrate
--print-vehicle` prints them all with the defaults).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

from ecu.calibration_design import FS_HZ, VehicleData

OPTIONAL_FLOAT_FIELDS = frozenset({"topmount_k_n_per_m"})
"""Fields that may be null (a rigid top mount)."""
DAMPER_TABLE_FIELDS = ("velocity_mps", "rebound_n", "compression_n")
"""The damper curve: breakpoints of equal count, each force at its velocity."""


class VehicleDataError(ValueError):
    """Vehicle data that cannot be calibrated (names the source, the field and why)."""


def vehicle_to_dict(vd: VehicleData | None = None) -> dict[str, Any]:
    """`vd` (default: the documented car) as a JSON-able dict, tuples as lists."""
    return {k: list(v) if isinstance(v, tuple) else v
            for k, v in dataclasses.asdict(vd or VehicleData()).items()}


def vehicle_from_dict(overrides: Mapping[str, Any], source: str = "vehicle data",
                      base: VehicleData | None = None) -> VehicleData:
    """`base` (default: the documented car) with `overrides` applied, every field checked
    against its default's type and length, then the car checked as a whole."""
    base = base or VehicleData()
    defaults = {f.name: getattr(base, f.name) for f in dataclasses.fields(VehicleData)}
    unknown = sorted(set(overrides) - set(defaults) - {"_comment"})
    if unknown:
        raise VehicleDataError(f"{source}: unknown field(s) {', '.join(unknown)} "
                               "(`shockbench calibrate --print-vehicle` lists them)")
    changed = {k: _coerce(f"{source}: {k}", v, defaults[k], k in OPTIONAL_FLOAT_FIELDS,
                          k in DAMPER_TABLE_FIELDS)
               for k, v in overrides.items() if k != "_comment"}
    vd = dataclasses.replace(base, **changed)
    try:
        check_vehicle(vd)
    except ValueError as err:
        raise VehicleDataError(f"{source}: {err}") from None
    return vd


def _number(where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise VehicleDataError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def _coerce(where: str, value: Any, default: Any, optional: bool, free_length: bool) -> Any:
    if value is None:
        if optional:
            return None
        raise VehicleDataError(f"{where}: may not be null")
    if isinstance(default, tuple):
        if not isinstance(value, list | tuple):
            raise VehicleDataError(f"{where}: expected a list of {len(default)} numbers, "
                                   f"got {value!r}")
        if not free_length and len(value) != len(default):
            raise VehicleDataError(f"{where}: expected {len(default)} values "
                                   f"(FL FR RL RR or the default's length), got {len(value)}")
        return tuple(_number(f"{where}[{i}]", x) for i, x in enumerate(value))
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise VehicleDataError(f"{where}: expected true or false, got {value!r}")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise VehicleDataError(f"{where}: expected an integer, got {value!r}")
        return value
    return _number(where, value)


def check_vehicle(vd: VehicleData) -> None:
    """ValueError naming the first field whose value no car can have."""
    v, reb, comp = vd.velocity_mps, vd.rebound_n, vd.compression_n
    if not len(v) == len(reb) == len(comp) or len(v) < 2:
        raise ValueError("velocity_mps, rebound_n and compression_n need the same number "
                         f"of breakpoints, at least 2 (got {len(v)}, {len(reb)}, {len(comp)})")
    if v[0] <= 0 or any(b <= a for a, b in zip(v, v[1:], strict=False)):
        raise ValueError(f"velocity_mps must be positive and increasing, got {list(v)}")
    for name, force in (("rebound_n", reb), ("compression_n", comp)):
        if force[0] <= 0 or any(b < a for a, b in zip(force, force[1:], strict=False)):
            raise ValueError(f"{name}: a damper's force must be positive and must not fall "
                             f"with velocity, got {list(force)}")
    for name in ("ks_n_per_m", "ms_design_kg", "ms_floor_kg", "ms_worn_ref_kg", "ms_min_kg",
                 "ms_max_kg", "ms_stiff_min_kg", "ms_worn_ref_stiff_kg"):
        if any(x <= 0 for x in getattr(vd, name)):
            raise ValueError(f"{name} must be > 0 at every corner, got {list(getattr(vd, name))}")
    if any(lo >= hi for lo, hi in zip(vd.ms_min_kg, vd.ms_max_kg, strict=True)):
        raise ValueError("ms_min_kg must be below ms_max_kg at every corner")
    if not 0 < vd.lp_hz < FS_HZ / 2:
        raise ValueError(f"lp_hz must be in (0, {FS_HZ / 2:g}) Hz, got {vd.lp_hz}")
    if vd.topmount_k_n_per_m is not None and vd.topmount_k_n_per_m <= 0:
        raise ValueError(f"topmount_k_n_per_m must be > 0 or null (rigid), got "
                         f"{vd.topmount_k_n_per_m}")
    if vd.topmount_c_ns_per_m < 0:
        raise ValueError(f"topmount_c_ns_per_m must be >= 0, got {vd.topmount_c_ns_per_m}")
    if not 0 < vd.worn_rough <= vd.worn < vd.ok <= 1.0:
        raise ValueError("thresholds must satisfy 0 < worn_rough <= worn < ok <= 1, got "
                         f"{vd.worn_rough}, {vd.worn}, {vd.ok}")
    if not 0 < vd.bumpstop_free_travel_m < vd.bumpstop_soft_end_m:
        raise ValueError("bumpstop_free_travel_m must be > 0 and below bumpstop_soft_end_m")
    if vd.bumpstop_soft_n_per_m <= 0 or vd.ride_height_lsb_m <= 0:
        raise ValueError("bumpstop_soft_n_per_m and ride_height_lsb_m must be > 0")
    if vd.friction_v0_mps <= 0 or vd.vrel_min_mps < 0:
        raise ValueError("friction_v0_mps must be > 0 and vrel_min_mps >= 0")
