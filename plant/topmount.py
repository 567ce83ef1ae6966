"""Top mount: a rubber bush (spring k || damper c) in series with damper and friction.

The node between damper rod and bush is massless, so its position is a first-order state.
Each evaluation solves the node's force balance for the damper velocity u:

    F_d(u) + F_f(u) = k (z_body - z_node) + c (v_body - v_wheel - u)

The left side is strictly increasing in u (damper slopes > 0, smoothed friction), the right
side decreasing, so the root is unique. Without friction the equation is piecewise
linear and solved exactly segment by segment; with friction Newton's method starts from
the caller's guess (the previous evaluation's u), falling back to a
bracketed Newton-bisection if it has not converged in a few steps.

The kernel passes the curves' precomputed segment slopes (damper.curve_slopes: no division
in the curve evaluation) and the previous evaluation's curve segment (no search from the
middle); the results are bit for bit those of computing both afresh.
"""

from __future__ import annotations

from numba import njit

from plant.damper import curve_slopes, damper_force_pre, friction_force_slope

NEWTON_TOL_MPS = 1e-10
NEWTON_LAST_STEP_MPS = 1e-6


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def solve_piecewise_pre(rhs: float, c: float, vel, force, slope, row: int, i0: int):
    """(u, segment) with damper_force(u) + c*u = rhs (exact: piecewise linear left side)."""
    n = vel.shape[1]
    i = min(max(i0, 0), n - 2)
    # g(vel[i]) = force[i] + c*vel[i] increases with i: walk to the segment holding rhs.
    while i < n - 2 and force[row, i + 1] + c * vel[row, i + 1] < rhs:
        i += 1
    while i > 0 and force[row, i] + c * vel[row, i] > rhs:
        i -= 1
    return vel[row, i] + (rhs - force[row, i] - c * vel[row, i]) / (slope[row, i] + c), i


@njit(cache=True, nogil=True, error_model="numpy")
def _solve_bracketed(rhs, c, vel, force, slope, row, fn, v0, i):
    """Newton-bisection between the frictionless solutions for rhs -+ friction_n (the
    friction force is bounded by +-friction_n). Rarely needed, so not inlined."""
    mid = vel.shape[1] // 2
    lo, _ = solve_piecewise_pre(rhs - fn, c, vel, force, slope, row, mid)
    hi, _ = solve_piecewise_pre(rhs + fn, c, vel, force, slope, row, mid)
    u = 0.5 * (lo + hi)
    for _ in range(100):
        f, b, i = damper_force_pre(u, vel, force, slope, row, i)
        ff, fs = friction_force_slope(u, fn, v0)
        g = f + ff + c * u - rhs
        if g > 0.0:
            hi = u
        else:
            lo = u
        un = u - g / (b + fs + c)
        if not (lo < un < hi):
            un = 0.5 * (lo + hi)
        if abs(un - u) < NEWTON_TOL_MPS:
            return un, i
        u = un
    return u, i


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def solve_fast(k_zrel: float, v_rel: float, c: float, vel, force, slope, row: int,
               friction_n: float, smoothing_mps: float, u_guess: float, i0: int):
    """(u, segment): the damper velocity of curve `row` and its curve segment.

    slope: the curves' segment slopes (damper.curve_slopes); u_guess and i0 only seed the
    iteration (the answer does not depend on them beyond NEWTON_TOL_MPS).
    """
    rhs = k_zrel + c * v_rel
    if friction_n == 0.0:
        return solve_piecewise_pre(rhs, c, vel, force, slope, row, i0)
    u = u_guess
    i = i0
    converged = False
    for _ in range(8):
        f, b, i = damper_force_pre(u, vel, force, slope, row, i)
        ff, fs = friction_force_slope(u, friction_n, smoothing_mps)
        du = (f + ff + c * u - rhs) / (b + fs + c)
        u -= du
        # Quadratic convergence: after a step below 1e-6 m/s the error is ~1e-10 m/s.
        if abs(du) < NEWTON_LAST_STEP_MPS:
            converged = True
            break
    if converged:
        return u, i
    # Slow convergence (a kink or the steep friction region): bracket and safeguard.
    return _solve_bracketed(rhs, c, vel, force, slope, row, friction_n, smoothing_mps, i)


def solve_damper_velocity(k_zrel: float, v_rel: float, c: float, vel, force, row: int,
                          friction_n: float, smoothing_mps: float, u_guess: float) -> float:
    """Damper velocity u (m/s) of curve `row` from the series force balance.

    k_zrel = k*(z_body - z_node), v_rel = v_body - v_wheel, c the bush damping, u_guess a
    starting point (only the iteration count, not the answer, depends on it). The kernel's
    own solver (solve_fast), for analysis and tests.
    """
    slope = curve_slopes(vel, force)
    u, _ = _solve_one(k_zrel, v_rel, c, vel, force, slope, row, friction_n, smoothing_mps,
                      u_guess, vel.shape[1] // 2)
    return u


@njit(cache=True, nogil=True, error_model="numpy")
def _solve_one(k_zrel, v_rel, c, vel, force, slope, row, friction_n, smoothing_mps,
               u_guess, i0):
    return solve_fast(k_zrel, v_rel, c, vel, force, slope, row, friction_n, smoothing_mps,
                      u_guess, i0)
