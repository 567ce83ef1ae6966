"""A ride-height (suspension travel) sensor per corner: travel in, 12-bit RIDE_HEIGHT counts out.

The measurand is the corner's geometric suspension compression (body-to-wheel distance
change at the strut), positive when compressed (body lower), relative to the *design* ride
height: the position the nominal car (design sprung mass, its spring, no friction) rests at
on a flat road. `plant.sim` computes it as ``z_wheel - z_strut_top`` in the model
coordinates (`plant.corner`: heights relative to exactly that design configuration), so a
heavier car reads positive, a lighter one negative, and jacking or friction hysteresis show
up as they happen.

Signal chain of `RideHeightSensor.read` (input and output at the bus rate, 200 Hz):

1. Low-pass: Butterworth of ``filter_order`` (2) at ``bandwidth_hz`` (20 Hz), run at the
   sample rate (scipy sosfilt), state kept across calls and initialised to the steady state
   of the first sample (no start-up transient). None: no filter.
2. Zero offset left after end-of-line calibration (``offset_mm``) and white noise of
   ``noise_rms_mm`` rms.
3. Output: rounded to counts of ``lsb_mm`` (0.05 mm, the DBC factor), saturated at
   +-``range_mm`` (the 12-bit signal's -2048..2047 at full range); ``saturation_count``
   counts saturated samples.

Chunked reads give exactly the output of one read of the concatenated input.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import scipy.signal

from dbc import codec

RIDE_HEIGHT_MESSAGE = "RIDE_HEIGHT"
RIDE_LSB_MM = float(codec.message(RIDE_HEIGHT_MESSAGE).get_signal_by_name("RIDE_HEIGHT_FL").scale)
"""0.05 mm: the DBC factor of RIDE_HEIGHT_<C> (raw = counts of this)."""
RAW_MIN = -2048
RAW_MAX = 2047
"""12-bit signed field limits; a value at a limit means the sensor saturated."""
MAX_RANGE_MM = round(RAW_MAX * RIDE_LSB_MM, 9)  # 102.35 mm
SEED_TAG = 0x52480000
"""Random streams of the ride-height sensors: default_rng([seed, SEED_TAG, corner, part]),
apart from every accelerometer stream, so adding the sensors changes no other output."""

NOMINAL_OFFSET_TOL_MM = 1.0
"""Zero offset after end-of-line calibration: per-part draws are uniform in +-this."""
NOMINAL_NOISE_RMS_MM = 0.1
NOMINAL_BANDWIDTH_HZ = 20.0
NOMINAL_FILTER_ORDER = 2


@dataclass(frozen=True)
class RideHeightSpec:
    """Ride-height sensor parameters (this part's offset included). Invalid values raise
    ValueError."""

    offset_mm: float = 0.0
    """Zero error after end-of-line calibration, mm (added to the reading)."""
    noise_rms_mm: float = 0.0
    """White output noise, mm rms."""
    bandwidth_hz: float | None = None
    """-3 dB corner of the Butterworth low-pass; None = no filter."""
    filter_order: int = NOMINAL_FILTER_ORDER
    lsb_mm: float = RIDE_LSB_MM
    """Output resolution, mm; must be the DBC factor (the bus carries these counts)."""
    range_mm: float = MAX_RANGE_MM
    """Readings saturate at +-range_mm (at most the 12-bit limit, 102.35 mm)."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.offset_mm) and abs(self.offset_mm) <= 10.0):
            raise ValueError(f"offset_mm must be within +-10 mm, got {self.offset_mm!r}")
        if not (math.isfinite(self.noise_rms_mm) and 0.0 <= self.noise_rms_mm <= 10.0):
            raise ValueError(f"noise_rms_mm must be in [0, 10] mm, got {self.noise_rms_mm!r}")
        if self.bandwidth_hz is not None and not (
                math.isfinite(self.bandwidth_hz) and self.bandwidth_hz > 0):
            raise ValueError(f"bandwidth_hz must be > 0 Hz or None, got {self.bandwidth_hz!r}")
        if not (int(self.filter_order) == self.filter_order and 1 <= self.filter_order <= 8):
            raise ValueError(f"filter_order must be in 1..8, got {self.filter_order!r}")
        if self.lsb_mm != RIDE_LSB_MM:
            raise ValueError(f"lsb_mm must be the RIDE_HEIGHT factor {RIDE_LSB_MM} mm, "
                             f"got {self.lsb_mm!r}")
        if not (math.isfinite(self.range_mm) and 0 < self.range_mm <= MAX_RANGE_MM + 1e-9):
            raise ValueError(f"range_mm must be in (0, {MAX_RANGE_MM:g}] mm, "
                             f"got {self.range_mm!r}")

    @classmethod
    def ideal(cls) -> RideHeightSpec:
        """No offset, noise or filter: the travel rounded to 0.05 mm, saturated at 12 bits."""
        return cls()

    @classmethod
    def nominal(cls, rng: np.random.Generator | None = None) -> RideHeightSpec:
        """A typical part: 0.1 mm rms noise, 2nd-order 20 Hz low-pass, offset drawn uniform
        in +-NOMINAL_OFFSET_TOL_MM from rng (one draw; without rng, offset 0)."""
        offset = 0.0 if rng is None else float(
            rng.uniform(-NOMINAL_OFFSET_TOL_MM, NOMINAL_OFFSET_TOL_MM))
        return cls(offset_mm=offset, noise_rms_mm=NOMINAL_NOISE_RMS_MM,
                   bandwidth_hz=NOMINAL_BANDWIDTH_HZ, filter_order=NOMINAL_FILTER_ORDER)

    @property
    def raw_limits(self) -> tuple[int, int]:
        """(lowest, highest) output count: -2048, 2047 at the full 102.35 mm range."""
        hi = min(RAW_MAX, int(round(self.range_mm / self.lsb_mm)))
        return (RAW_MIN if hi == RAW_MAX else -hi), hi

    def to_params(self) -> dict[str, Any]:
        return asdict(self)


class RideHeightSensor:
    """One stateful ride-height sensor at `rate_hz`; successive reads continue the stream."""

    def __init__(self, spec: RideHeightSpec, rate_hz: int, rng: np.random.Generator) -> None:
        if int(rate_hz) != rate_hz or rate_hz <= 0:
            raise ValueError(f"rate_hz must be a positive integer, got {rate_hz!r}")
        self.spec = spec
        self.rate_hz = int(rate_hz)
        self._rng = rng
        self._sos: np.ndarray | None = None
        if spec.bandwidth_hz is not None:
            if not spec.bandwidth_hz < 0.5 * self.rate_hz:
                raise ValueError(f"bandwidth_hz must be below rate_hz / 2 = "
                                 f"{0.5 * self.rate_hz:g} Hz, got {spec.bandwidth_hz!r}")
            self._sos = scipy.signal.butter(spec.filter_order, spec.bandwidth_hz, btype="low",
                                            fs=self.rate_hz, output="sos")
        self._zi: np.ndarray | None = None
        self._lo, self._hi = spec.raw_limits
        self.saturation_count = 0
        """Output samples saturated at the range so far."""

    def read(self, travel_mm: np.ndarray) -> np.ndarray:
        """Compression from the design ride height (mm, + = compressed) at rate_hz in, int16
        counts of 0.05 mm out (one per input sample)."""
        x = np.asarray(travel_mm, dtype=np.float64)
        if x.ndim != 1:
            raise ValueError(f"ride-height input must be 1-D, got shape {x.shape}")
        if x.size == 0:
            return np.zeros(0, dtype=np.int16)
        if not np.all(np.isfinite(x)):
            raise ValueError("ride-height input must be finite")
        if self._sos is not None:
            if self._zi is None:
                self._zi = scipy.signal.sosfilt_zi(self._sos) * x[0]
            x, self._zi = scipy.signal.sosfilt(self._sos, x, zi=self._zi)
        else:
            x = x.copy()
        x += self.spec.offset_mm
        if self.spec.noise_rms_mm > 0:
            x += self.spec.noise_rms_mm * self._rng.standard_normal(x.size)
        counts = np.rint(x / self.spec.lsb_mm)
        over = (counts < self._lo) | (counts > self._hi)
        if over.any():
            self.saturation_count += int(np.count_nonzero(over))
            np.clip(counts, self._lo, self._hi, out=counts)
        return counts.astype(np.int16)
