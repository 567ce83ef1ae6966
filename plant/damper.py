"""The damper: piecewise-linear asymmetric force-velocity curve, plus strut friction.

Sign convention: damper velocity `v` > 0 is extension (rebound); the force is then
positive (tension: it pulls body and wheel together). Compression gives negative force.
Kernel functions take 2-D curve arrays (one row per corner) and a row index, so the hot
loop makes no array views (each view costs reference counting).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from plant.params import DAMPER_TABLES, DamperTable

N_POINTS = 15  # breakpoints per curve: 7 compression, the origin, 7 rebound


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
    """A linear damper F = c v, on the same breakpoints as the thesis tables."""
    if not c_ns_per_m > 0.0:
        raise ValueError(f"linear damper coefficient must be > 0 Ns/m, got {c_ns_per_m}")
    vel, _ = curve_arrays("nominal")
    return vel, c_ns_per_m * vel


def curve_slopes(vel: np.ndarray, force: np.ndarray) -> np.ndarray:
    """Segment slopes (Ns/m) of curves (rows of vel, force): the kernel's precomputed table.

    The same IEEE operation as `damper_force_slope` does on the fly, so both give the same
    bits; shape (rows, n - 1).
    """
    vel2, force2 = np.atleast_2d(vel), np.atleast_2d(force)
    return np.ascontiguousarray(np.diff(force2, axis=1) / np.diff(vel2, axis=1))


def check_health(health: float) -> float:
    if not 0.2 <= health <= 1.2:
        raise ValueError(f"damper health must be in [0.2, 1.2], got {health}")
    return health


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def segment_from(v: float, vel: np.ndarray, row: int, i: int) -> int:
    """Index i of the segment [vel[row, i], vel[row, i+1]] holding v, searched from i.

    The end segments extrapolate, so any v maps to 0 <= i <= n - 2.
    """
    n = vel.shape[1]
    if i < 0:
        i = 0
    elif i > n - 2:
        i = n - 2
    while i < n - 2 and v > vel[row, i + 1]:
        i += 1
    while i > 0 and v < vel[row, i]:
        i -= 1
    return i


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def damper_force_slope(v: float, vel: np.ndarray, force: np.ndarray, row: int, i0: int):
    """(force N, slope Ns/m, segment) of curve `row` at velocity v, searching from i0."""
    i = segment_from(v, vel, row, i0)
    slope = (force[row, i + 1] - force[row, i]) / (vel[row, i + 1] - vel[row, i])
    return force[row, i] + slope * (v - vel[row, i]), slope, i


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def damper_force_pre(v: float, vel: np.ndarray, force: np.ndarray, slope: np.ndarray,
                     row: int, i0: int):
    """damper_force_slope with the segment slopes precomputed (curve_slopes): no division."""
    i = segment_from(v, vel, row, i0)
    b = slope[row, i]
    return force[row, i] + b * (v - vel[row, i]), b, i


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def friction_force_slope(v: float, force_n: float, smoothing_mps: float):
    """(friction force, its derivative in v): F_f * v / sqrt(v^2 + v0^2).

    A smoothed Coulomb law like F_f * tanh(v / v0) (same slope F_f / v0 at zero, same
    limits +-F_f), but needing only a square root, which keeps the inner loop fast.
    """
    if force_n == 0.0:
        return 0.0, 0.0
    q = v * v + smoothing_mps * smoothing_mps
    r = 1.0 / np.sqrt(q)
    return force_n * v * r, force_n * smoothing_mps * smoothing_mps * r / q


def force_n(
    v_mps: np.ndarray | float, table: DamperTable | str = "nominal", health: float = 1.0
) -> np.ndarray:
    """Vectorised damper force for analysis and plots (the kernel's own curve code)."""
    vel, force = curve_arrays(table, health)
    v2, f2 = vel.reshape(1, -1), force.reshape(1, -1)
    v = np.atleast_1d(np.asarray(v_mps, dtype=np.float64))
    return np.array([damper_force_slope(float(x), v2, f2, 0, N_POINTS // 2)[0] for x in v])
