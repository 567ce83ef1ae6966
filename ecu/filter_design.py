"""Offline filter design (runs on a PC, not in the core): scipy second-order sections to the
integer coefficient tables of ``ecu.core.biquad``."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy import signal

from ecu.core.biquad import MAX_POST_SHIFT, BiquadCoeffsQ31
from ecu.core.fixmath import Q31_MAX, Q31_MIN


def min_post_shift(sos: np.ndarray) -> int:
    """Smallest post_shift for which every coefficient (b0 b1 b2 -a1 -a2) fits int32."""
    sos = _check_sos(sos)
    coeffs = np.concatenate([sos[:, 0:3], -sos[:, 4:6]], axis=1)
    for ps in range(MAX_POST_SHIFT + 1):
        scaled = np.rint(coeffs * float(1 << (31 - ps)))
        if scaled.max() <= Q31_MAX and scaled.min() >= Q31_MIN:
            return ps
    raise ValueError(f"sos coefficients too large for post_shift <= {MAX_POST_SHIFT}")


def sos_to_q31(sos: np.ndarray, post_shift: int | None = None) -> BiquadCoeffsQ31:
    """Quantise scipy ``sos`` (rows b0 b1 b2 a0 a1 a2, a0 = 1) to a ``BiquadCoeffsQ31``.

    Coefficients are rounded to nearest at scale ``2**(31 - post_shift)``; the smallest
    post_shift that fits is chosen when none is given. Raises ``ValueError`` on a bad table.
    """
    sos = _check_sos(sos)
    ps = min_post_shift(sos) if post_shift is None else int(post_shift)
    scale = float(1 << (31 - ps))
    stages = []
    for b0, b1, b2, _a0, a1, a2 in sos:
        words = tuple(int(np.rint(c * scale)) for c in (b0, b1, b2, -a1, -a2))
        stages.append(words)
    return BiquadCoeffsQ31(stages_q31=tuple(stages), post_shift=ps)  # type: ignore[arg-type]


def q31_to_sos(coeffs: BiquadCoeffsQ31) -> np.ndarray:
    """The float sos the integer table actually implements (for reference comparisons)."""
    scale = float(1 << (31 - coeffs.post_shift))
    rows = [
        [b0 / scale, b1 / scale, b2 / scale, 1.0, -na1 / scale, -na2 / scale]
        for b0, b1, b2, na1, na2 in coeffs.stages_q31
    ]
    return np.array(rows, dtype=np.float64)


def butter_q31(
    order: int,
    cutoff_hz: float | Sequence[float],
    btype: str,
    fs_hz: float,
    post_shift: int | None = None,
) -> BiquadCoeffsQ31:
    """Butterworth design straight to integer coefficients (``scipy.signal.butter``)."""
    sos = signal.butter(order, cutoff_hz, btype=btype, fs=fs_hz, output="sos")
    return sos_to_q31(sos, post_shift)


def _check_sos(sos: np.ndarray) -> np.ndarray:
    arr = np.asarray(sos, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 6 or arr.shape[0] < 1:
        raise ValueError(f"sos must have shape (n, 6), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("sos contains non-finite coefficients")
    if not np.allclose(arr[:, 3], 1.0):
        raise ValueError("sos rows must be normalised (a0 == 1)")
    return arr
