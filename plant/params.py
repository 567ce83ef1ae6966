"""Vehicle parameters: frozen dataclasses with units in the field names.

Front corner values are the thesis's Table 3.1; the basic linear corner is Table 2.1;
damper curves are Tables 3.2-3.4. Everything else (rear corner, geometry, anti-roll bars,
bumpstop, top mount, friction) is chosen here and justified in docs/plant.md.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from dbc import STANDARD_GRAVITY_MPS2

GRAVITY_MPS2 = STANDARD_GRAVITY_MPS2


@dataclass(frozen=True)
class DamperTable:
    """A force-velocity table: positive speeds, rebound and compression force magnitudes."""

    name: str
    velocity_mps: tuple[float, ...]
    rebound_n: tuple[float, ...]
    compression_n: tuple[float, ...]

    def __post_init__(self) -> None:
        n = len(self.velocity_mps)
        if n < 1 or len(self.rebound_n) != n or len(self.compression_n) != n:
            raise ValueError(f"damper table {self.name!r}: rows of unequal length")
        if any(b <= a for a, b in zip((0.0,) + self.velocity_mps, self.velocity_mps, strict=False)):
            raise ValueError(f"damper table {self.name!r}: velocities must increase from > 0")


_THESIS_VELOCITY_MPS = (0.05, 0.1, 0.3, 0.6, 1.0, 1.2, 1.5)

#: Thesis Table 3.2, nominal damper.
DAMPER_NOMINAL = DamperTable(
    "nominal",
    _THESIS_VELOCITY_MPS,
    (421, 735, 1303, 1649, 2127, 2362, 2744),
    (284, 343, 461, 627, 862, 1000, 1196),
)
#: Thesis Table 3.3, 20 % degraded damper.
DAMPER_DEGRADED_20 = DamperTable(
    "degraded20",
    _THESIS_VELOCITY_MPS,
    (336, 588, 1024, 1319, 1701, 1889, 2195),
    (227, 274, 368, 501, 689, 800, 956),
)
#: Thesis Table 3.4, 30 % degraded damper.
DAMPER_DEGRADED_30 = DamperTable(
    "degraded30",
    _THESIS_VELOCITY_MPS,
    (294, 514, 912, 1154, 1488, 1653, 1920),
    (198, 240, 322, 438, 603, 700, 837),
)
DAMPER_TABLES: dict[str, DamperTable] = {
    t.name: t for t in (DAMPER_NOMINAL, DAMPER_DEGRADED_20, DAMPER_DEGRADED_30)
}


@dataclass(frozen=True)
class BumpstopParams:
    """Jounce bumper (two-stage, thesis 3.3 / Fig 3.6) and rebound stop.

    Travels are measured from the static ride height at the design load.
    """

    free_travel_m: float = 0.027  # thesis: spring alone up to 27 mm compression
    soft_end_m: float = 0.070  # thesis: soft (linear) region up to 70 mm
    soft_n_per_m: float = 60_000.0  # chosen: ~2x the spring rate
    hard_n_per_m: float = 600_000.0  # chosen: controls wheel travel beyond 70 mm
    contact_damping_ns_per_m: float = 500.0
    transition_m: float = 0.002  # force ramps in smoothly over this penetration
    rebound_travel_m: float = 0.080  # top-out after 80 mm extension
    rebound_n_per_m: float = 500_000.0
    rebound_damping_ns_per_m: float = 500.0


@dataclass(frozen=True)
class TopMountParams:
    """Rubber bush between strut (damper rod) and body, in series with the damper."""

    k_n_per_m: float = 2_000_000.0  # 2000 N/mm
    c_ns_per_m: float = 3_000.0  # loss factor ~0.09 at 10 Hz


@dataclass(frozen=True)
class CornerParams:
    """One suspension corner. `ms_kg` is the design sprung mass (sets spring preload)."""

    ms_kg: float
    mus_kg: float
    ks_n_per_m: float
    kt_n_per_m: float
    ct_ns_per_m: float
    bumpstop: BumpstopParams = field(default_factory=BumpstopParams)


#: Thesis Table 3.1, the front corner.
FRONT_CORNER = CornerParams(ms_kg=566.0, mus_kg=54.0, ks_n_per_m=28_000.0,
                            kt_n_per_m=160_000.0, ct_ns_per_m=100.0)
#: Chosen rear corner: lighter, slightly higher body frequency (1.17 Hz vs 1.12 Hz).
REAR_CORNER = CornerParams(ms_kg=480.0, mus_kg=50.0, ks_n_per_m=26_000.0,
                           kt_n_per_m=160_000.0, ct_ns_per_m=100.0)
#: Thesis Table 2.1, the basic linear corner (use with a linear damper of 980 Ns/m).
BASIC_LINEAR_CORNER = CornerParams(ms_kg=240.0, mus_kg=36.0, ks_n_per_m=16_000.0,
                                   kt_n_per_m=160_000.0, ct_ns_per_m=100.0)
BASIC_LINEAR_CS_NS_PER_M = 980.0


@dataclass(frozen=True)
class VehicleParams:
    """Rigid-body geometry and anti-roll bars of the full vehicle."""

    wheelbase_m: float = 2.90
    track_front_m: float = 1.60
    track_rear_m: float = 1.60
    # Iyy = pitch_dynamic_index * sum(m_i x_i^2); 1.0 means the two axles ride independently.
    pitch_dynamic_index: float = 1.0
    # Ixx = roll_inertia_ratio * sum(m_i y_i^2) (body mass is not all at the track edges).
    roll_inertia_ratio: float = 0.7
    # Anti-roll bar rate at the wheel: force per metre of left-right deflection difference.
    arb_front_n_per_m: float = 15_000.0
    arb_rear_n_per_m: float = 8_000.0


@dataclass(frozen=True)
class FrictionParams:
    """Strut Coulomb friction, smoothed: F = force_n * v / sqrt(v**2 + smoothing_mps**2)
    (tanh-like: slope force_n / smoothing_mps at rest, limits +-force_n)."""

    force_n: float = 50.0
    smoothing_mps: float = 0.005


def to_jsonable(obj: Any) -> Any:
    """A JSON-able dict of a (nested) parameter dataclass."""
    return asdict(obj)
