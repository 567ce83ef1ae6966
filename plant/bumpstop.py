"""Jounce bumper and rebound stop, smoothed like Simscape's translational hard stop.

Compression `x` is measured from the static ride height at the design load (positive when
the wheel moves up towards the body). Beyond the free travel the bumper force ramps in
smoothly over `transition_m` (a cubic smoothstep on stiffness and damping), is linear
(soft) up to `soft_end_m`, then adds the hard rate. The stop can only push.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from plant.params import BumpstopParams

# Index of each field in the packed array the kernel reads.
FREE, SOFT_END, K_SOFT, K_HARD, C_CONTACT, TRANS, REB_TRAVEL, K_REB, C_REB = range(9)
N_FIELDS = 9


def pack(p: BumpstopParams) -> np.ndarray:
    return np.array([p.free_travel_m, p.soft_end_m, p.soft_n_per_m, p.hard_n_per_m,
                     p.contact_damping_ns_per_m, p.transition_m, p.rebound_travel_m,
                     p.rebound_n_per_m, p.rebound_damping_ns_per_m])


@njit(cache=True, nogil=True, error_model="numpy")
def _smoothstep(s: float) -> float:
    if s <= 0.0:
        return 0.0
    if s >= 1.0:
        return 1.0
    return s * s * (3.0 - 2.0 * s)


@njit(cache=True, nogil=True, error_model="numpy")
def _stop(pen: float, rate: float, k: float, c: float, trans: float) -> float:
    """One-sided stop: force >= 0 for penetration pen (m) and penetration rate (m/s)."""
    if pen <= 0.0:
        return 0.0
    w = _smoothstep(pen / trans) if trans > 0.0 else 1.0
    f = w * (k * pen + c * rate)
    return f if f > 0.0 else 0.0


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def bumpstop_force(x: float, xdot: float, p: np.ndarray, row: int, o: int):
    """(force, elastic part) in N at compression x and rate xdot; > 0 pushes body up.

    p[row, o:o + N_FIELDS] holds the packed parameters. Rebound-stop force is negative
    (pulls body down, wheel up). The elastic part (the force at zero rate) is what the
    energy balance counts as stored; the rest is dissipated.
    """
    f = 0.0
    f_el = 0.0
    pen = x - p[row, o + FREE]
    if pen > 0.0:
        k = p[row, o + K_SOFT]
        c = p[row, o + C_CONTACT]
        tr = p[row, o + TRANS]
        f = _stop(pen, xdot, k, c, tr)
        f_el = _stop(pen, 0.0, k, 0.0, tr)
        hard = x - p[row, o + SOFT_END]
        if hard > 0.0:
            fh = _stop(hard, 0.0, p[row, o + K_HARD], 0.0, tr)
            f += fh
            f_el += fh
    elif p[row, o + REB_TRAVEL] > 0.0 and -x > p[row, o + REB_TRAVEL]:
        pen = -x - p[row, o + REB_TRAVEL]
        k = p[row, o + K_REB]
        tr = p[row, o + TRANS]
        f = -_stop(pen, -xdot, k, p[row, o + C_REB], tr)
        f_el = -_stop(pen, 0.0, k, 0.0, tr)
    return f, f_el


def static_force_n(x_m: np.ndarray, p: BumpstopParams) -> np.ndarray:
    """Elastic bumpstop force at zero rate (for plots such as thesis Fig 3.6)."""
    packed = pack(p).reshape(1, -1)
    return np.array([bumpstop_force(float(x), 0.0, packed, 0, 0)[0]
                     for x in np.atleast_1d(x_m)])
