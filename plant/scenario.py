"""What to simulate: one frozen dataclass with every option, and parsers for CLI text."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from typing import Any

from plant.params import (
    DAMPER_TABLES,
    FRONT_CORNER,
    REAR_CORNER,
    CornerParams,
    TopMountParams,
    VehicleParams,
)
from plant.ride_height import RideHeightSpec
from plant.road import ISO8608_GD_N0_M3, RoadTrack

CORNERS: tuple[str, ...] = ("fl", "fr", "rl", "rr")
MODELS = ("full", "quarter")
SENSORS = ("ideal", "mems", "mems-trimmed")
EVENT_KINDS = ("pothole", "bump")
ROAD_FLAT = "flat"  # no roughness at all (tests, drop tests)
BUS_RATE_HZ = 200


@dataclass(frozen=True)
class RoadEvent:
    """A pothole (depth) or speed bump (height) centred on track position x_m.

    Track coordinates: the rear axle starts at x = 0 and the front axle at x = wheelbase,
    so the front reaches x_m at distance x_m - wheelbase, the rear at distance x_m.
    """

    kind: str
    x_m: float
    size_m: float
    length_m: float
    side: str = "both"

    def __post_init__(self) -> None:
        if self.kind not in EVENT_KINDS:
            raise ValueError(f"unknown road event {self.kind!r} (known: {', '.join(EVENT_KINDS)})")
        if self.kind == "bump" and self.side != "both":
            raise ValueError("a speed bump spans both tracks (side must be 'both')")
        if self.side not in ("left", "right", "both"):
            raise ValueError(f"unknown {self.kind} side {self.side!r} (known: left, right, both)")
        what = "depth" if self.kind == "pothole" else "height"
        if not (math.isfinite(self.x_m) and self.x_m >= 0):
            raise ValueError(f"{self.kind} position must be >= 0 m, got {self.x_m:g}")
        if not (math.isfinite(self.size_m) and 0 < self.size_m <= 0.5):
            raise ValueError(f"{self.kind} {what} must be in (0, 0.5] m, got {self.size_m:g}")
        if not (math.isfinite(self.length_m) and 0 < self.length_m <= 100):
            raise ValueError(f"{self.kind} length must be in (0, 100] m, got {self.length_m:g}")


def _check_corner(name: str) -> str:
    c = name.strip().lower()
    if c not in CORNERS:
        raise ValueError(f"unknown corner {name!r} (known: FL, FR, RL, RR)")
    return c


def _per_corner(value: Any, what: str, default: float) -> tuple[float, ...]:
    """Normalise a mapping corner -> value (others `default`) or a 4-sequence to a 4-tuple."""
    if isinstance(value, Mapping):
        out = dict.fromkeys(CORNERS, default)
        for k, v in value.items():
            out[_check_corner(str(k))] = float(v)
        return tuple(out[c] for c in CORNERS)
    t = tuple(float(v) for v in value)
    if len(t) != 4:
        raise ValueError(f"{what} needs 4 values (FL, FR, RL, RR), got {len(t)}")
    return t


def _parse_pairs(text: str, what: str) -> dict[str, float]:
    out: dict[str, float] = {}
    for item in text.split(","):
        item = item.strip()
        if not item:
            continue
        name, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"bad {what} item {item!r}: expected CORNER=VALUE, e.g. FL=0.7")
        try:
            number = float(value)
        except ValueError:
            raise ValueError(f"bad {what} value {value!r} for {name.strip()!r}") from None
        key = name.strip().lower()
        targets = {"f": ("fl", "fr"), "r": ("rl", "rr")}.get(key) or (_check_corner(key),)
        for c in targets:
            out[c] = number
    if not out:
        raise ValueError(f"empty {what} {text!r}")
    return out


def parse_health(text: str) -> dict[str, float]:
    """'FL=0.7,RR=0.8' -> health of every corner (unnamed corners 1.0); F=/R= set an axle."""
    health = dict.fromkeys(CORNERS, 1.0)
    health.update(_parse_pairs(text, "health"))
    for c, h in health.items():
        if not (math.isfinite(h) and 0.2 <= h <= 1.2):
            raise ValueError(f"health of {c.upper()} must be in [0.2, 1.2], got {h:g}")
    return health


def parse_load(text: str) -> dict[str, float]:
    """Sprung mass per corner, kg: '600' (every corner), 'F=600,R=500' or 'FL=610,...'.

    Corners not named keep their design load.
    """
    try:
        value = float(text)
    except ValueError:
        return _parse_pairs(text, "load")
    return dict.fromkeys(CORNERS, value)


@dataclass(frozen=True)
class Scenario:
    """Every option of one simulation run. Invalid values raise ValueError."""

    road_class: str = "B"
    speed_kph: float = 60.0
    duration_s: float = 10.0
    seed: int = 0
    model: str = "full"
    corners: tuple[str, ...] = CORNERS
    health: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0)  # FL FR RL RR (a mapping is accepted)
    damper_table: str = "nominal"  # base curve scaled by health: nominal/degraded20/degraded30
    damper_linear_ns_per_m: float | None = None  # linear damper instead of the table
    bumpstop: bool = True
    sensor: str = "ideal"
    load_kg: tuple[float, ...] | None = None  # sprung mass per corner; None = design load
    friction_n: float = 50.0
    friction_smoothing_mps: float = 0.005
    topmount: bool = True
    speed_profile: str | None = None  # plant.speed.parse_speed_profile text; overrides speed
    events: tuple[RoadEvent, ...] = ()
    track: RoadTrack | None = field(default=None, compare=False)  # overrides road_class
    front: CornerParams = FRONT_CORNER
    rear: CornerParams = REAR_CORNER
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    topmount_params: TopMountParams = field(default_factory=TopMountParams)
    dt_s: float = 0.0005
    road_dx_m: float = 0.02
    initial_body_offset_m: float = 0.0  # lifts the body at t = 0 (drop tests)
    # Ride-height (suspension travel) sensor per corner, RIDE_HEIGHT frames: False = none
    # (SimResult.ride_raw is {}). ride_height_spec None = RideHeightSpec.nominal drawn per
    # corner (offset in +-1 mm); a spec = that sensor on every corner (e.g. .ideal()).
    ride_height_sensors: bool = True
    ride_height_spec: RideHeightSpec | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        rc = self.road_class.strip().upper() if self.road_class.lower() != ROAD_FLAT else ROAD_FLAT
        if self.track is None and rc not in ISO8608_GD_N0_M3 and rc != ROAD_FLAT:
            raise ValueError(
                f"unknown road class {self.road_class!r} (known: A-H or 'flat')")
        set_(self, "road_class", rc)
        if not (math.isfinite(self.speed_kph) and 0.0 <= self.speed_kph <= 400.0):
            raise ValueError(f"speed must be in [0, 400] km/h, got {self.speed_kph:g}")
        if not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise ValueError(f"duration must be > 0 s, got {self.duration_s:g}")
        if self.model not in MODELS:
            raise ValueError(f"unknown model {self.model!r} (known: full, quarter)")
        corners = tuple(_check_corner(c) for c in self.corners)
        if not corners or len(set(corners)) != len(corners):
            raise ValueError(f"corners must be distinct and non-empty, got {self.corners!r}")
        set_(self, "corners", tuple(c for c in CORNERS if c in corners))
        health = _per_corner(self.health, "health", 1.0)
        for c, h in zip(CORNERS, health, strict=True):
            if not (math.isfinite(h) and 0.2 <= h <= 1.2):
                raise ValueError(f"health of {c.upper()} must be in [0.2, 1.2], got {h:g}")
        set_(self, "health", health)
        if self.damper_table not in DAMPER_TABLES:
            raise ValueError(f"unknown damper table {self.damper_table!r} "
                             f"(known: {', '.join(DAMPER_TABLES)})")
        if self.damper_linear_ns_per_m is not None and not (
                math.isfinite(self.damper_linear_ns_per_m) and self.damper_linear_ns_per_m > 0):
            raise ValueError(f"linear damper must be > 0 Ns/m, got {self.damper_linear_ns_per_m}")
        if self.sensor not in SENSORS:
            raise ValueError(f"unknown sensor {self.sensor!r} (known: {', '.join(SENSORS)})")
        if self.load_kg is not None:
            design = (self.front.ms_kg, self.front.ms_kg, self.rear.ms_kg, self.rear.ms_kg)
            raw = self.load_kg
            if isinstance(raw, Mapping):
                merged = dict(zip(CORNERS, design, strict=True))
                merged.update({_check_corner(str(k)): float(v) for k, v in raw.items()})
                load = tuple(merged[c] for c in CORNERS)
            else:
                load = _per_corner(raw, "load", 0.0)
            for c, m in zip(CORNERS, load, strict=True):
                if not (math.isfinite(m) and 50.0 <= m <= 2000.0):
                    raise ValueError(f"load of {c.upper()} must be in [50, 2000] kg, got {m:g}")
            set_(self, "load_kg", load)
        if not (math.isfinite(self.friction_n) and 0.0 <= self.friction_n <= 1000.0):
            raise ValueError(f"strut friction must be in [0, 1000] N, got {self.friction_n:g}")
        if not self.friction_smoothing_mps > 0:
            raise ValueError("friction smoothing velocity must be > 0 m/s")
        steps_per_sample = 1.0 / (self.dt_s * BUS_RATE_HZ)
        if not (self.dt_s > 0 and abs(steps_per_sample - round(steps_per_sample)) < 1e-9
                and 1.0 / self.dt_s <= 100_000):
            raise ValueError(f"dt_s must divide the {BUS_RATE_HZ} Hz sample period, "
                             f"got {self.dt_s}")
        if self.speed_profile is not None:
            from plant.speed import parse_speed_profile
            parse_speed_profile(self.speed_profile)  # raises ValueError naming the text
        set_(self, "events", tuple(self.events))
        if not isinstance(self.ride_height_sensors, bool):
            raise ValueError(f"ride_height_sensors must be True or False, "
                             f"got {self.ride_height_sensors!r}")
        if self.ride_height_spec is not None and not isinstance(self.ride_height_spec,
                                                                 RideHeightSpec):
            raise ValueError(f"ride_height_spec must be a RideHeightSpec or None, "
                             f"got {type(self.ride_height_spec).__name__}")

    @property
    def input_rate_hz(self) -> int:
        """Integration (= sensor input) rate."""
        return int(round(1.0 / self.dt_s))

    @property
    def n_samples(self) -> int:
        """Output samples at the bus rate."""
        return int(round(self.duration_s * BUS_RATE_HZ))

    def health_of(self, corner: str) -> float:
        return self.health[CORNERS.index(corner)]

    def with_(self, **changes: Any) -> Scenario:
        return replace(self, **changes)

    def to_params(self) -> dict[str, Any]:
        """JSON-able dict of the options (track omitted: it is described by class+seed)."""
        from dataclasses import asdict, is_dataclass
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "track":
                out["custom_track"] = v is not None
            elif f.name == "events":
                out["events"] = [asdict(e) for e in v]
            elif is_dataclass(v):
                out[f.name] = asdict(v)  # type: ignore[arg-type]
            elif isinstance(v, tuple):
                out[f.name] = list(v)
            else:
                out[f.name] = v
        return out
