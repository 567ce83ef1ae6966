"""Tyre: a preloaded spring and damper that cannot pull (the wheel may leave the road)."""

from __future__ import annotations

from numba import njit


@njit(cache=True, nogil=True, error_model="numpy")
def tyre_force(preload_n: float, deflection_m: float, rate_mps: float,
               kt_n_per_m: float, ct_ns_per_m: float) -> float:
    """Upward force on the wheel: max(0, preload + kt*deflection + ct*rate)."""
    f = preload_n + kt_n_per_m * deflection_m + ct_ns_per_m * rate_mps
    return f if f > 0.0 else 0.0
