"""ISO 8608 random road profiles over distance, two wheel tracks, plus discrete events.

Generation: the displacement PSD of ISO 8608 (waviness w = 2),
``Gd(n) = Gd(n0) * (n / n0) ** -2`` with ``n0 = 0.1`` cycles/m, is realised as a sum of
harmonics with random phases (ISO 8608 Annex / Shinozuka method), evaluated by one inverse
real FFT. Each harmonic at wavenumber ``n_k`` (spacing ``dn``) has the deterministic amplitude
``sqrt(2 * Gd(n_k) * dn)``, so every realisation carries the class PSD exactly in each bin and
only the phases are random. The band is ``n_min_cpm <= n < n_max_cpm``, by default 0.01
cycles/m (100 m wavelength) to the grid Nyquist ``1 / (2 dx)``; the FFT length is at least
``4 / (n_min_cpm * dx)`` samples so the lower band edge is resolved on short tracks.

Two tracks: the right track reuses every left harmonic with the phase shifted by a random
``delta_k`` drawn from a normal law of standard deviation ``sqrt(-2 ln gamma(n_k))``, so
``E[exp(j delta)] = gamma(n)``. Both tracks keep the class amplitude in every bin (same
PSD) and their cross-spectrum is ``gamma(n) * Gd(n)``: the magnitude-squared coherence that
``scipy.signal.coherence`` measures is ``gamma(n) ** 2``. ``gamma`` is the coherence of an
isotropic surface with w = 2 (Heath 1987; Kamash & Robson 1978): ``gamma(n) = x K1(x)``,
``x = 2 pi n B``, ``B`` the track width (1.55 m), ``K1`` the modified Bessel function of the
second kind. It is 1 at long wavelengths and falls with ``n * B`` (0.5 at about n*B = 0.13).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

import numpy as np
import scipy.fft
import scipy.signal
import scipy.special

N0_CYCLES_PER_M = 0.1
"""Reference wavenumber of ISO 8608, cycles/m."""

ISO8608_GD_N0_M3: dict[str, float] = {
    "A": 16e-6,
    "B": 64e-6,
    "C": 256e-6,
    "D": 1024e-6,
    "E": 4096e-6,
    "F": 16384e-6,
    "G": 65536e-6,
    "H": 262144e-6,
}
"""ISO 8608 geometric-mean displacement PSD Gd(n0) per class, m^3 (= m^2 per cycle/m)."""

ISO8608_N_MAX_CYCLES_PER_M = 2.83
"""Upper end of the ISO 8608 classification band; the grid must resolve it."""

DEFAULT_TRACK_WIDTH_M = 1.55
SIDES = ("left", "right")


@dataclass(frozen=True, eq=False)
class RoadTrack:
    """Left and right wheel-track elevations, m, on a uniform grid x = i * dx_m from x = 0.

    The arrays are made read-only so the dataclass is frozen in fact.
    """

    dx_m: float
    left_m: np.ndarray
    right_m: np.ndarray

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dx_m) and self.dx_m > 0):
            raise ValueError(f"road track dx_m must be a positive number, got {self.dx_m!r}")
        left = np.array(self.left_m, dtype=np.float64)
        right = np.array(self.right_m, dtype=np.float64)
        if left.ndim != 1 or right.shape != left.shape:
            raise ValueError(
                f"road track left_m and right_m must be 1-D of equal length, "
                f"got shapes {left.shape} and {right.shape}"
            )
        if left.size < 2:
            raise ValueError(f"road track needs at least 2 samples, got {left.size}")
        if not (np.all(np.isfinite(left)) and np.all(np.isfinite(right))):
            raise ValueError("road track elevations must be finite")
        left.flags.writeable = False
        right.flags.writeable = False
        object.__setattr__(self, "left_m", left)
        object.__setattr__(self, "right_m", right)

    @property
    def n_samples(self) -> int:
        return int(self.left_m.size)

    @property
    def length_m(self) -> float:
        """Distance covered, m: the last grid point is at x = length_m."""
        return (self.n_samples - 1) * self.dx_m

    def x_m(self) -> np.ndarray:
        """Grid positions, m."""
        return np.arange(self.n_samples) * self.dx_m

    def side_m(self, side: str) -> np.ndarray:
        """The elevation array of one side ("left" or "right")."""
        if side == "left":
            return self.left_m
        if side == "right":
            return self.right_m
        raise ValueError(f"unknown road side {side!r}; expected 'left' or 'right'")

    def elevation_m(self, side: str, x_m: np.ndarray | float) -> np.ndarray:
        """Elevation of one track at positions x_m (linear interpolation), m.

        Raises ValueError for positions before 0 or beyond the end of the track.
        """
        z = self.side_m(side)
        x = np.asarray(x_m, dtype=np.float64)
        if x.size:
            lo, hi = float(np.min(x)), float(np.max(x))
            if not (math.isfinite(lo) and math.isfinite(hi)):
                raise ValueError("road position x_m must be finite")
            # A tolerance of a part in 1e9 of a step absorbs float round-off at the end.
            if lo < -1e-9 * self.dx_m:
                raise ValueError(f"road position x_m={lo:.3f} m is before the track start (0 m)")
            if hi > self.length_m + 1e-9 * self.dx_m:
                raise ValueError(
                    f"road position x_m={hi:.3f} m is beyond the end of the road track "
                    f"({self.length_m:.3f} m); generate a longer track"
                )
        # Uniform grid: index arithmetic instead of a search (the sim calls this per chunk).
        u = x / self.dx_m
        i = np.clip(np.floor(u), 0, self.n_samples - 2).astype(np.intp)
        w = np.clip(u - i, 0.0, 1.0)
        return z[i] * (1.0 - w) + z[i + 1] * w


def isotropic_coherence(n_cycles_per_m: np.ndarray | float, track_width_m: float) -> np.ndarray:
    """Coherence gamma(n) between parallel tracks B apart on an isotropic w = 2 surface.

    ``gamma = x K1(x)`` with ``x = 2 pi n B`` (real, in [0, 1]); the magnitude-squared
    coherence is ``gamma ** 2``.
    """
    if not (math.isfinite(track_width_m) and track_width_m >= 0):
        raise ValueError(f"track_width_m must be >= 0, got {track_width_m!r}")
    x = 2.0 * np.pi * np.abs(np.asarray(n_cycles_per_m, dtype=np.float64)) * track_width_m
    with np.errstate(invalid="ignore", over="ignore"):
        g = x * scipy.special.k1(x)
    return np.where(x > 0, np.nan_to_num(g, nan=0.0), 1.0)


def road_class_gd_n0_m3(road_class: str) -> float:
    """Gd(n0) of an ISO 8608 class ("A".."H", case-insensitive), m^3."""
    key = str(road_class).strip().upper()
    if key not in ISO8608_GD_N0_M3:
        raise ValueError(
            f"unknown ISO 8608 road class {road_class!r}; expected one of "
            f"{', '.join(ISO8608_GD_N0_M3)}"
        )
    return ISO8608_GD_N0_M3[key]


def iso8608_psd_m3(road_class: str, n_cycles_per_m: np.ndarray | float) -> np.ndarray:
    """ISO 8608 displacement PSD Gd(n) of a class, m^3, for n > 0 (w = 2)."""
    n = np.asarray(n_cycles_per_m, dtype=np.float64)
    return road_class_gd_n0_m3(road_class) * (n / N0_CYCLES_PER_M) ** -2.0


@functools.lru_cache(maxsize=64)
def _spectrum_design(gd_n0_m3: float, n_fft: int, dx_m: float, n_min_cpm: float,
                     n_max_cpm: float, track_width_m: float
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The seed-independent part of generate_track, shared read-only: (bins in the band,
    their amplitudes m, the left-right phase spread sqrt(-2 ln gamma)). The coherence's
    Bessel function cost about 2 ms per track, more than the rest of the generation."""
    dn_cpm = 1.0 / (n_fft * dx_m)
    n_bins = n_fft // 2 + 1
    n_cpm = np.arange(n_bins) * dn_cpm
    in_band = (n_cpm >= n_min_cpm) & (n_cpm < n_max_cpm)
    if n_fft % 2 == 0:
        in_band[-1] = False  # the Nyquist bin is real-only; leave it empty
    n_band = n_cpm[in_band]
    amp_m = np.sqrt(2.0 * gd_n0_m3 * (n_band / N0_CYCLES_PER_M) ** -2.0 * dn_cpm)
    gamma = np.clip(isotropic_coherence(n_band, track_width_m), 1e-12, 1.0)
    spread = np.sqrt(-2.0 * np.log(gamma))
    for a in (in_band, amp_m, spread):
        a.flags.writeable = False
    return in_band, amp_m, spread


def generate_track(
    road_class: str,
    length_m: float,
    seed: int,
    dx_m: float = 0.02,
    *,
    n_min_cpm: float = 0.01,
    n_max_cpm: float | None = None,
    track_width_m: float = DEFAULT_TRACK_WIDTH_M,
) -> RoadTrack:
    """A random ISO 8608 road of class A..H, length_m long on a dx_m grid, from seed.

    n_min_cpm / n_max_cpm bound the generated wavenumber band, cycles/m (default 0.01 to the
    grid Nyquist 1/(2 dx_m)); track_width_m sets the left/right coherence (0 = identical).
    The same arguments always give the same track.
    """
    gd_n0_m3 = road_class_gd_n0_m3(road_class)
    if not (math.isfinite(dx_m) and dx_m > 0):
        raise ValueError(f"road dx_m must be positive, got {dx_m!r}")
    nyquist_cpm = 0.5 / dx_m
    if nyquist_cpm < ISO8608_N_MAX_CYCLES_PER_M:
        raise ValueError(
            f"road dx_m={dx_m} m is too coarse: it must resolve the ISO 8608 band up to "
            f"{ISO8608_N_MAX_CYCLES_PER_M} cycles/m (dx_m <= "
            f"{0.5 / ISO8608_N_MAX_CYCLES_PER_M:.4f} m)"
        )
    if not (math.isfinite(length_m) and length_m >= 2 * dx_m):
        raise ValueError(f"road length_m must be at least 2 * dx_m, got {length_m!r}")
    if n_max_cpm is None:
        n_max_cpm = nyquist_cpm
    if not (math.isfinite(n_min_cpm) and 0 < n_min_cpm < n_max_cpm <= nyquist_cpm):
        raise ValueError(
            f"road band must satisfy 0 < n_min_cpm < n_max_cpm <= 1/(2 dx_m) = "
            f"{nyquist_cpm:g} cycles/m, got n_min_cpm={n_min_cpm!r}, n_max_cpm={n_max_cpm!r}"
        )
    if not (math.isfinite(track_width_m) and track_width_m >= 0):
        raise ValueError(f"track_width_m must be >= 0, got {track_width_m!r}")

    n_samples = int(math.floor(length_m / dx_m + 1e-9)) + 1
    n_fft = scipy.fft.next_fast_len(max(n_samples, int(math.ceil(4.0 / (n_min_cpm * dx_m)))))
    n_bins = n_fft // 2 + 1
    in_band, amp_m, spread = _spectrum_design(gd_n0_m3, n_fft, dx_m, n_min_cpm, n_max_cpm,
                                              track_width_m)
    rng = np.random.default_rng(seed)
    phase_left = rng.uniform(0.0, 2.0 * np.pi, amp_m.size)
    delta = rng.standard_normal(amp_m.size) * spread

    def realise(phase: np.ndarray) -> np.ndarray:
        spectrum = np.zeros(n_bins, dtype=np.complex128)
        spectrum[in_band] = 0.5 * n_fft * amp_m * np.exp(1j * phase)
        return scipy.fft.irfft(spectrum, n=n_fft)[:n_samples]

    return RoadTrack(dx_m=dx_m, left_m=realise(phase_left), right_m=realise(phase_left + delta))


def _event_shape(track: RoadTrack, x_m: float, length_m: float, what: str) -> np.ndarray:
    """Raised-cosine bump of unit height centred on x_m, length_m long, on the track grid."""
    if not (math.isfinite(length_m) and length_m > 0):
        raise ValueError(f"{what} length_m must be positive, got {length_m!r}")
    if length_m < 2 * track.dx_m:
        raise ValueError(
            f"{what} length_m={length_m} m is shorter than two road grid steps "
            f"({2 * track.dx_m} m); use a finer dx_m"
        )
    if not math.isfinite(x_m):
        raise ValueError(f"{what} position x_m must be finite, got {x_m!r}")
    half = 0.5 * length_m
    if x_m - half < 0 or x_m + half > track.length_m:
        raise ValueError(
            f"{what} at x_m={x_m} m with length {length_m} m does not fit on the road track "
            f"(0 to {track.length_m:.3f} m)"
        )
    u = (track.x_m() - x_m) / length_m
    return np.where(np.abs(u) <= 0.5, 0.5 * (1.0 + np.cos(2.0 * np.pi * u)), 0.0)


def with_pothole(
    track: RoadTrack, x_m: float, depth_m: float, length_m: float, side: str = "both"
) -> RoadTrack:
    """A copy of track with a raised-cosine dip of depth_m, length_m long, centred on x_m.

    The dip is added to the random profile; side is "left", "right" or "both".
    """
    if not (math.isfinite(depth_m) and depth_m > 0):
        raise ValueError(f"pothole depth_m must be positive, got {depth_m!r}")
    if side not in ("left", "right", "both"):
        raise ValueError(f"unknown pothole side {side!r}; expected 'left', 'right' or 'both'")
    dip_m = -depth_m * _event_shape(track, x_m, length_m, "pothole")
    left = track.left_m + dip_m if side in ("left", "both") else track.left_m
    right = track.right_m + dip_m if side in ("right", "both") else track.right_m
    return replace(track, left_m=left, right_m=right)


def with_speed_bump(track: RoadTrack, x_m: float, height_m: float, length_m: float) -> RoadTrack:
    """A copy of track with a raised-cosine hump of height_m, length_m long, centred on x_m,
    across both tracks."""
    if not (math.isfinite(height_m) and height_m > 0):
        raise ValueError(f"speed bump height_m must be positive, got {height_m!r}")
    hump_m = height_m * _event_shape(track, x_m, length_m, "speed bump")
    return replace(track, left_m=track.left_m + hump_m, right_m=track.right_m + hump_m)


def spatial_psd(
    elevation_m: np.ndarray, dx_m: float, segment_m: float = 200.0
) -> tuple[np.ndarray, np.ndarray]:
    """One-sided displacement PSD of a profile by Welch (Hann, 50 % overlap).

    Returns (n in cycles/m, PSD in m^3). Segments are about segment_m long (a power of two of
    samples, at most the whole profile).
    """
    z = np.asarray(elevation_m, dtype=np.float64)
    if z.ndim != 1 or z.size < 8:
        raise ValueError(f"spatial_psd needs a 1-D profile of at least 8 samples, got {z.shape}")
    if not (math.isfinite(dx_m) and dx_m > 0):
        raise ValueError(f"spatial_psd dx_m must be positive, got {dx_m!r}")
    if not (math.isfinite(segment_m) and segment_m > 0):
        raise ValueError(f"spatial_psd segment_m must be positive, got {segment_m!r}")
    nperseg = min(z.size, 2 ** max(3, int(round(math.log2(segment_m / dx_m)))))
    n_cpm, psd_m3 = scipy.signal.welch(z, fs=1.0 / dx_m, nperseg=nperseg)
    return n_cpm, psd_m3
