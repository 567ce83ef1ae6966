"""The damper: piecewise-linear asymmetric force-velocity curve, plus strut friction.

Sign convention: damper velocity `v` > 0 is extension (rebound); the force is then
positive (tension: it pulls body and wheel together). Compression gives negative force.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from plant.params import DAMPER_TABLES, DamperTable


def curve_arrays(
    table: DamperTable | str, health: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """Breakpoints (velocity m/s, force N) through the origin, both signs, scaled by health.

    Compression forces go to negative velocities; beyond the last point the kernel
    extrapolates the last segment linearly.
    """
    if isinstance(table, str):
        try:
            table = DAMPER_TABLES[table]
        except KeyError:
            raise ValueError(
                f"unknown damper table {table!r} (known: {', '.join(DAMPER_TABLES)})"
            ) from None
    check_health(health)
    v = np.asarray(table.velocity_mps, dtype=np.float64)
    reb = np.asarray(table.rebound_n, dtype=np.float64)
    comp = np.asarray(table.compression_n, dtype=np.float64)
    vel = np.concatenate([-v[::-1], [0.0], v])
    force = health * np.concatenate([-comp[::-1], [0.0], reb])
    return vel, force


def linear_curve_arrays(c_ns_per_m: float) -> tuple[np.ndarray, np.ndarray]:
    """A linear damper F = c v as a (trivial) breakpoint table."""
    if not c_ns_per_m >= 0.0:
        raise ValueError(f"linear damper coefficient must be >= 0 Ns/m, got {c_ns_per_m}")
    vel = np.array([-1.0, 0.0, 1.0])
    return vel, c_ns_per_m * vel


def check_health(health: float) -> float:
    if not 0.2 <= health <= 1.2:
        raise ValueError(f"damper health must be in [0.2, 1.2], got {health}")
    return health


@njit(cache=True, nogil=True)
def segment_from(v: float, vel: np.ndarray, i: int) -> int:
    """Index i of the segment [vel[i], vel[i+1]] used for v, searched from a guess i.

    The end segments extrapolate, so any v maps to 0 <= i <= len(vel) - 2.
    """
    n = vel.shape[0]
    if i < 0:
        i = 0
    elif i > n - 2:
        i = n - 2
    while i < n - 2 and v > vel[i + 1]:
        i += 1
    while i > 0 and v < vel[i]:
        i -= 1
    return i


@njit(cache=True, nogil=True)
def damper_force(v: float, vel: np.ndarray, force: np.ndarray) -> float:
    """Damper force (N) at velocity v (m/s), piecewise linear with end extrapolation."""
    i = segment_from(v, vel, vel.shape[0] // 2)
    slope = (force[i + 1] - force[i]) / (vel[i + 1] - vel[i])
    return force[i] + slope * (v - vel[i])


@njit(cache=True, nogil=True)
def damper_force_slope(v: float, vel: np.ndarray, force: np.ndarray, i0: int):
    """(force, slope, segment) at v, searching from segment i0."""
    i = segment_from(v, vel, i0)
    slope = (force[i + 1] - force[i]) / (vel[i + 1] - vel[i])
    return force[i] + slope * (v - vel[i]), slope, i


@njit(cache=True, nogil=True)
def friction_force(v: float, force_n: float, smoothing_mps: float) -> float:
    """Smoothed Coulomb friction at the strut sliding velocity."""
    if force_n == 0.0:
        return 0.0
    return force_n * np.tanh(v / smoothing_mps)


@njit(cache=True, nogil=True)
def friction_slope(v: float, force_n: float, smoothing_mps: float) -> float:
    if force_n == 0.0:
        return 0.0
    t = np.tanh(v / smoothing_mps)
    return force_n * (1.0 - t * t) / smoothing_mps


def force_n(
    v_mps: np.ndarray | float, table: DamperTable | str = "nominal", health: float = 1.0
) -> np.ndarray:
    """Vectorised damper force for analysis and plots (same curve as the kernel)."""
    vel, force = curve_arrays(table, health)
    v = np.atleast_1d(np.asarray(v_mps, dtype=np.float64))
    return np.array([damper_force(float(x), vel, force) for x in v])
