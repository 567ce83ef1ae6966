"""Errors added to the bus counts after a simulation, and a start offset (a log that starts
while driving): what the evaluation campaign puts between the plant and the ECU.

`apply_output_errors(result, errors)` drops the first `skip_s` seconds (time restarts at 0)
and adds to every sensor's int16 counts, in corner order body then wheel, a fixed offset
drawn uniformly in +-`bias_counts` and white noise of std `noise_counts`, then clips at the
full scale +-`range_g` * 2048 counts. The random stream is seeded by (seed, 0xE7A1).
Ride-height counts (`ride_raw`) get the same skip, no extra error.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from plant.scenario import BUS_RATE_HZ

INT16_MAX = 32767
COUNTS_PER_G = 2048
MAX_RANGE_G = 16.0
SEED_TAG = 0xE7A1


@dataclass(frozen=True)
class OutputErrors:
    """Start offset and extra sensor errors on the bus counts. Invalid values raise ValueError."""

    skip_s: float = 0.0
    noise_counts: float = 0.0  # white noise std, counts
    bias_counts: float = 0.0  # each sensor's offset is drawn in +-this, counts
    range_g: float = MAX_RANGE_G  # counts clip at +-range_g * 2048
    seed: int = 0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.skip_s) and self.skip_s >= 0):
            raise ValueError(f"skip must be >= 0 s, got {self.skip_s:g}")
        k = self.skip_s * BUS_RATE_HZ
        if abs(k - round(k)) > 1e-6:
            raise ValueError(f"skip must be a whole number of {1000 // BUS_RATE_HZ} ms samples, "
                             f"got {self.skip_s:g} s")
        if not (math.isfinite(self.noise_counts) and 0 <= self.noise_counts <= 10_000):
            raise ValueError(f"extra noise must be in [0, 10000] counts, got {self.noise_counts:g}")
        if not (math.isfinite(self.bias_counts) and 0 <= self.bias_counts <= 10_000):
            raise ValueError(f"extra bias must be in [0, 10000] counts, got {self.bias_counts:g}")
        if not (math.isfinite(self.range_g) and 0 < self.range_g <= MAX_RANGE_G):
            raise ValueError(f"sensor range must be in (0, {MAX_RANGE_G:g}] g, "
                             f"got {self.range_g:g}")

    @property
    def skip_samples(self) -> int:
        return int(round(self.skip_s * BUS_RATE_HZ))

    @property
    def is_identity(self) -> bool:
        """True when applying changes nothing."""
        return (self.skip_s == 0 and self.noise_counts == 0 and self.bias_counts == 0
                and self.range_g == MAX_RANGE_G)

    def to_params(self) -> dict[str, Any]:
        return asdict(self)


def perturb_counts(raw: np.ndarray, noise_counts: float, bias_counts: float, range_g: float,
                   rng: np.random.Generator) -> np.ndarray:
    """Extra sensor error on int16 counts: white noise (std), a fixed offset, and clipping at
    the sensor's full scale; rounded and returned as int16."""
    x = raw.astype(np.float64) + bias_counts
    if noise_counts > 0:
        x = x + rng.normal(0.0, noise_counts, size=x.shape)
    full = min(INT16_MAX, int(round(range_g * COUNTS_PER_G)))
    return np.clip(np.round(x), -full - (1 if full == INT16_MAX else 0), full).astype(np.int16)


def apply_output_errors(result: Any, errors: OutputErrors) -> Any:
    """A plant.sim.SimResult of `result` as the bus carries it with `errors` applied; its
    params gain "output_errors". ValueError if the skip leaves no sample."""
    from plant.sim import SimResult

    k0 = errors.skip_samples
    if k0 >= len(result.time_s):
        raise ValueError(f"skip of {errors.skip_s:g} s leaves no sample of the "
                         f"{len(result.time_s) / BUS_RATE_HZ:g} s run")
    rng = np.random.default_rng([errors.seed, SEED_TAG])
    body: dict[str, np.ndarray] = {}
    wheel: dict[str, np.ndarray] = {}
    for c in result.corners:
        for src, dst in ((result.body_raw, body), (result.wheel_raw, wheel)):
            bias = float(rng.uniform(-errors.bias_counts, errors.bias_counts))
            dst[c] = perturb_counts(np.asarray(src[c])[k0:], errors.noise_counts, bias,
                                    errors.range_g, rng)
    params = dict(result.params)
    params["output_errors"] = errors.to_params()
    return SimResult(time_s=np.asarray(result.time_s)[k0:] - errors.skip_s,
                     speed_kph=np.asarray(result.speed_kph)[k0:], corners=tuple(result.corners),
                     body_raw=body, wheel_raw=wheel,
                     truth={k: np.asarray(v)[k0:] for k, v in result.truth.items()},
                     params=params,
                     ride_raw={k: np.asarray(v)[k0:]
                               for k, v in getattr(result, "ride_raw", {}).items()})
