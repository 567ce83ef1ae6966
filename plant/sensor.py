"""A MEMS accelerometer as a real +-16 g part reads it: specific force in, int16 counts out.

Signal chain of `Accelerometer.read` (filtered mode, ``internal_rate_hz`` set):

1. ADC: the input (an integer multiple K of ``internal_rate_hz``) passes a sinc^2
   decimator, the triangular FIR of two cascaded K-sample moving averages (what a
   sigma-delta front end's decimator does), and every K-th sample is kept: internal
   sample j is the filter output at the end of its period, input index j*K + K - 1.
2. Sensing errors: ``f * (1 + scale_error) + bias_mps2`` plus white noise of one-sided density
   ``noise_density_ug_per_rthz``, generated at the internal rate (std ``D * sqrt(fs / 2)``)
   so the density is right in every band after filtering and decimation.
3. Front-end range: clipped to +-range_g (counted in ``adc_clip_count``).
4. Digital anti-alias low-pass: Butterworth of ``antialias_order`` at ``antialias_cutoff_hz``
   run at the internal rate (scipy sosfilt), state kept across calls and initialised to the
   steady state of the first sample, so there is no start-up transient.
5. Decimation to the output rate (every M-th internal sample, M = internal / output rate,
   phase kept across calls): output sample k is the internal sample at t = k / output rate.
6. Output register: rounded to int16 counts of 1/2048 g (`dbc.ACCEL_LSB_MPS2`), saturated at
   the range and at int16. ``clip_count`` counts output samples flagged as clipped: the
   register saturated, or the front end clipped since the previous output sample (like a
   part's sticky overflow status bit); ``last_clip_flags`` holds the flags of the last read.

Point-sampling mode (``internal_rate_hz=None``, as `AccelSpec.ideal`): output sample k is the
input sample at t = k / output rate, exactly; no ADC filter and no low-pass, then steps 2, 3, 6
(noise, if any, generated at the output rate).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import scipy.signal

from dbc import ACCEL_LSB_MPS2, STANDARD_GRAVITY_MPS2

INT16_MIN = -32768
INT16_MAX = 32767
MAX_RANGE_G = 16.0
"""The int16 word at 1/2048 g spans +-16 g: a wider range cannot be represented."""

# Typical values of a BMI088 / ADXL-class +-16 g part (data-sheet orders of magnitude).
MEMS_NOISE_DENSITY_UG_PER_RTHZ = 180.0
MEMS_BIAS_MPS2 = 0.2
"""Fixed zero-g offset of `AccelSpec.mems()` without rng, m/s^2 (about 20 mg)."""
MEMS_BIAS_TOL_MPS2 = 0.4
"""Zero-g offset tolerance, m/s^2 (about +-40 mg): per-part draws are uniform in +-tol."""
MEMS_SCALE_ERROR = 0.005
"""Fixed sensitivity error of `AccelSpec.mems()` without rng (+0.5 %)."""
MEMS_SCALE_TOL = 0.02
"""Sensitivity tolerance (+-2 %): per-part draws are uniform in +-tol."""
MEMS_INTERNAL_RATE_HZ = 1000
MEMS_ANTIALIAS_CUTOFF_HZ = 40.0
MEMS_ANTIALIAS_ORDER = 6


@dataclass(frozen=True)
class AccelSpec:
    """Accelerometer parameters. bias and scale error are the values this part applies."""

    noise_density_ug_per_rthz: float
    bias_mps2: float
    scale_error: float
    """Fractional sensitivity error: 0.01 reads 1 % high."""
    range_g: float = MAX_RANGE_G
    internal_rate_hz: int | None = MEMS_INTERNAL_RATE_HZ
    """ADC rate; None = point-sample the input at the output rate (no filter)."""
    antialias_cutoff_hz: float | None = MEMS_ANTIALIAS_CUTOFF_HZ
    """-3 dB corner of the digital low-pass; None = no filter."""
    antialias_order: int = MEMS_ANTIALIAS_ORDER

    def __post_init__(self) -> None:
        if not (math.isfinite(self.noise_density_ug_per_rthz) and
                self.noise_density_ug_per_rthz >= 0):
            raise ValueError(
                f"noise_density_ug_per_rthz must be >= 0, got {self.noise_density_ug_per_rthz!r}"
            )
        if not math.isfinite(self.bias_mps2):
            raise ValueError(f"bias_mps2 must be finite, got {self.bias_mps2!r}")
        if not (math.isfinite(self.scale_error) and -0.5 < self.scale_error < 0.5):
            raise ValueError(f"scale_error must be within +-0.5, got {self.scale_error!r}")
        if not (math.isfinite(self.range_g) and 0 < self.range_g <= MAX_RANGE_G):
            raise ValueError(
                f"range_g must be in (0, {MAX_RANGE_G:g}] g (int16 at 1/2048 g), "
                f"got {self.range_g!r}"
            )
        if self.internal_rate_hz is not None and (
            int(self.internal_rate_hz) != self.internal_rate_hz or self.internal_rate_hz <= 0
        ):
            raise ValueError(
                f"internal_rate_hz must be a positive integer, got {self.internal_rate_hz!r}"
            )
        if self.antialias_cutoff_hz is not None:
            if self.internal_rate_hz is None:
                raise ValueError("an anti-alias filter needs internal_rate_hz")
            if not (0 < self.antialias_cutoff_hz < 0.5 * self.internal_rate_hz):
                raise ValueError(
                    f"antialias_cutoff_hz must be in (0, internal_rate_hz / 2 = "
                    f"{0.5 * self.internal_rate_hz:g}) Hz, got {self.antialias_cutoff_hz!r}"
                )
            if not (1 <= self.antialias_order <= 12):
                raise ValueError(
                    f"antialias_order must be in 1..12, got {self.antialias_order!r}"
                )

    @classmethod
    def ideal(cls) -> AccelSpec:
        """No noise, bias, scale error or filter: exact point sampling, int16 counts."""
        return cls(0.0, 0.0, 0.0, internal_rate_hz=None, antialias_cutoff_hz=None)

    @classmethod
    def mems(cls, rng: np.random.Generator | None = None,
             scale_trimmed: bool = False) -> AccelSpec:
        """A typical +-16 g MEMS part: 180 ug/sqrt(Hz), 1 kHz ADC, 6th-order 40 Hz low-pass.

        Without rng: fixed bias MEMS_BIAS_MPS2 and scale error MEMS_SCALE_ERROR. With rng:
        this part's bias and scale error drawn uniformly within +-MEMS_BIAS_TOL_MPS2 and
        +-MEMS_SCALE_TOL (one draw of each, in that order). `scale_trimmed`: the part's
        sensitivity was trimmed at end of line, so its scale error is 0; the draws are the
        same, so its bias and noise equal those of the untrimmed part.
        """
        if rng is None:
            bias, scale = MEMS_BIAS_MPS2, MEMS_SCALE_ERROR
        else:
            bias = float(rng.uniform(-MEMS_BIAS_TOL_MPS2, MEMS_BIAS_TOL_MPS2))
            scale = float(rng.uniform(-MEMS_SCALE_TOL, MEMS_SCALE_TOL))
        return cls(MEMS_NOISE_DENSITY_UG_PER_RTHZ, bias, 0.0 if scale_trimmed else scale)

    def to_params(self) -> dict[str, float | int | None]:
        """JSON-able parameters."""
        return {
            "noise_density_ug_per_rthz": self.noise_density_ug_per_rthz,
            "bias_mps2": self.bias_mps2,
            "scale_error": self.scale_error,
            "range_g": self.range_g,
            "internal_rate_hz": self.internal_rate_hz,
            "antialias_cutoff_hz": self.antialias_cutoff_hz,
            "antialias_order": self.antialias_order,
        }


@functools.lru_cache(maxsize=16)
def _butter_lowpass_sos(order: int, cutoff_hz: float, rate_hz: int) -> np.ndarray:
    """The anti-alias filter design, shared by every sensor of the same spec (never mutated:
    scipy's sosfilt needs a writeable buffer, so it is not flagged read-only)."""
    return scipy.signal.butter(order, cutoff_hz, btype="low", fs=rate_hz, output="sos")


@functools.lru_cache(maxsize=16)
def _lowpass_unit_zi(order: int, cutoff_hz: float, rate_hz: int) -> np.ndarray:
    """sosfilt_zi of the design (steady state for a unit input), shared and read-only:
    solving for it costs about 1 ms, more than filtering a 10 s chunk."""
    zi = scipy.signal.sosfilt_zi(_butter_lowpass_sos(order, cutoff_hz, rate_hz))
    zi.flags.writeable = False
    return zi


class Accelerometer:
    """One stateful sensor. Successive `read` calls continue the same stream seamlessly:
    chunked input gives exactly the output of one call on the concatenated input."""

    def __init__(self, spec: AccelSpec, output_rate_hz: int, rng: np.random.Generator) -> None:
        if int(output_rate_hz) != output_rate_hz or output_rate_hz <= 0:
            raise ValueError(f"output_rate_hz must be a positive integer, got {output_rate_hz!r}")
        self.spec = spec
        self.output_rate_hz = int(output_rate_hz)
        self._rng = rng
        internal = spec.internal_rate_hz
        self._point_sampling = internal is None
        self._internal_rate_hz = self.output_rate_hz if internal is None else int(internal)
        if self._internal_rate_hz % self.output_rate_hz:
            raise ValueError(
                f"sensor internal_rate_hz={self._internal_rate_hz} must be an integer multiple "
                f"of output_rate_hz={self.output_rate_hz}"
            )
        self._decimation = self._internal_rate_hz // self.output_rate_hz
        self._sos: np.ndarray | None = None
        if spec.antialias_cutoff_hz is not None:
            self._sos = _butter_lowpass_sos(
                spec.antialias_order, spec.antialias_cutoff_hz, self._internal_rate_hz
            )
        self._noise_std_mps2 = (
            spec.noise_density_ug_per_rthz * 1e-6 * STANDARD_GRAVITY_MPS2
            * math.sqrt(0.5 * self._internal_rate_hz)
        )
        self._range_mps2 = spec.range_g * STANDARD_GRAVITY_MPS2
        full_scale = int(round(spec.range_g / (ACCEL_LSB_MPS2 / STANDARD_GRAVITY_MPS2)))
        self._count_lo = max(INT16_MIN, -full_scale)
        self._count_hi = min(INT16_MAX, full_scale)
        self._input_rate_hz: int | None = None
        self._n_consumed = 0  # input samples consumed
        self._n_internal = 0  # internal samples produced
        self._adc_taps: np.ndarray | None = None
        self._adc_hist = np.zeros(0)
        self._zi: np.ndarray | None = None
        self._clip_pending = 0  # front-end clips after the last output sample
        self.last_clip_flags = np.zeros(0, dtype=bool)
        """Per-output-sample clip flags of the last read."""
        self.clip_count = 0
        """Output samples flagged as clipped so far (see the module docstring, step 6)."""
        self.adc_clip_count = 0
        """Internal (ADC) samples clipped at +-range_g so far."""

    @property
    def internal_rate_hz(self) -> int:
        return self._internal_rate_hz

    def read(self, specific_force_mps2: np.ndarray, input_rate_hz: int) -> np.ndarray:
        """Turn a chunk of vertical specific force, m/s^2 at input_rate_hz, into int16 counts
        at output_rate_hz (as many samples as fall due in this chunk)."""
        x = np.asarray(specific_force_mps2, dtype=np.float64)
        if x.ndim != 1:
            raise ValueError(f"sensor input must be 1-D, got shape {x.shape}")
        if x.size and not np.all(np.isfinite(x)):
            raise ValueError("sensor input specific force must be finite")
        self._check_rate(input_rate_hz)
        if x.size == 0:
            self.last_clip_flags = np.zeros(0, dtype=bool)
            return np.zeros(0, dtype=np.int16)
        internal = self._adc(x, int(input_rate_hz))
        if internal.size == 0:
            self.last_clip_flags = np.zeros(0, dtype=bool)
            return np.zeros(0, dtype=np.int16)

        sensed = internal * (1.0 + self.spec.scale_error) + self.spec.bias_mps2
        first_steady = min(max(float(sensed[0]), -self._range_mps2), self._range_mps2)
        if self._noise_std_mps2 > 0:
            sensed += self._noise_std_mps2 * self._rng.standard_normal(sensed.size)
        over = np.abs(sensed) > self._range_mps2
        n_over = int(np.count_nonzero(over))
        if n_over:
            self.adc_clip_count += n_over
            np.clip(sensed, -self._range_mps2, self._range_mps2, out=sensed)

        if self._sos is not None:
            if self._zi is None:
                spec = self.spec
                assert spec.antialias_cutoff_hz is not None
                self._zi = _lowpass_unit_zi(spec.antialias_order, spec.antialias_cutoff_hz,
                                            self._internal_rate_hz) * first_steady
            sensed, self._zi = scipy.signal.sosfilt(self._sos, sensed, zi=self._zi)
        first = (-self._n_internal) % self._decimation
        self._n_internal += sensed.size
        counts = np.rint(sensed[first::self._decimation] * (1.0 / ACCEL_LSB_MPS2))
        flags = (counts < self._count_lo) | (counts > self._count_hi)
        if flags.any():
            np.clip(counts, self._count_lo, self._count_hi, out=counts)
        if n_over or self._clip_pending:
            self._flag_front_end_clips(over, first, flags)
        self.clip_count += int(np.count_nonzero(flags))
        self.last_clip_flags = flags
        return counts.astype(np.int16)

    def _flag_front_end_clips(self, over: np.ndarray, first: int, flags: np.ndarray) -> None:
        """Set flags[k] if the front end clipped since the output sample before k (sticky)."""
        pick = np.arange(first, over.size, self._decimation)
        over_before = np.concatenate(([0], np.cumsum(over)))
        if pick.size == 0:
            self._clip_pending += int(over_before[-1])
            return
        n_since = np.diff(over_before[pick + 1], prepend=0)
        n_since[0] += self._clip_pending
        flags |= n_since > 0
        self._clip_pending = int(over_before[-1] - over_before[pick[-1] + 1])

    def _adc(self, x: np.ndarray, input_rate_hz: int) -> np.ndarray:
        """Input-rate samples to internal-rate samples (point sampling or sinc^2 decimator)."""
        if self._point_sampling:
            step = input_rate_hz // self.output_rate_hz
            first = (-self._n_consumed) % step
            self._n_consumed += x.size
            return x[first::step]
        k = input_rate_hz // self._internal_rate_hz
        first = (k - 1 - self._n_consumed) % k
        self._n_consumed += x.size
        if k == 1:
            return x.copy()
        if self._adc_taps is None:
            box = np.ones(k) / k
            self._adc_taps = np.convolve(box, box)  # sinc^2: triangle of 2k - 1 taps
            self._adc_hist = np.full(2 * k - 2, x[0])  # steady state of the first sample
        n_hist = 2 * k - 2
        buf = np.concatenate((self._adc_hist, x))
        self._adc_hist = buf[-n_hist:]
        n_out = (x.size - first + k - 1) // k
        start = first + n_hist  # buffer index of the first kept sample
        stop = start + k * (n_out - 1) + 1
        acc = np.zeros(n_out)
        for i, tap in enumerate(self._adc_taps):
            acc += tap * buf[start - i:stop - i:k]
        return acc

    def _check_rate(self, input_rate_hz: int) -> None:
        if int(input_rate_hz) != input_rate_hz or input_rate_hz <= 0:
            raise ValueError(f"sensor input_rate_hz must be a positive integer, got "
                             f"{input_rate_hz!r}")
        base = self.output_rate_hz if self._point_sampling else self._internal_rate_hz
        if int(input_rate_hz) % base:
            what = "output_rate_hz" if self._point_sampling else "internal_rate_hz"
            raise ValueError(
                f"sensor input_rate_hz={input_rate_hz} must be an integer multiple of "
                f"{what}={base}"
            )
        if self._input_rate_hz is None:
            self._input_rate_hz = int(input_rate_hz)
        elif self._input_rate_hz != int(input_rate_hz):
            raise ValueError(
                f"sensor input_rate_hz changed from {self._input_rate_hz} to {input_rate_hz} "
                f"mid-stream"
            )
