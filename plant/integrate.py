"""Fixed-step classical Runge-Kutta (RK4) over a chunk of precomputed road input.

The road is sampled at half steps (index 2n at t_n, 2n+1 at t_n + dt/2), which is what
RK4's stages need. The accelerations recorded for step n are those of stage 1, i.e. the
exact model accelerations at t_n, so the sensor input is the model's own output at the
integration rate. See docs/plant.md for why RK4 at 0.5 ms.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from plant import corner as cn
from plant import model_full, model_quarter

MODEL_QUARTER = 0
MODEL_FULL = 1


@njit(cache=True, nogil=True)
def _rhs(model, y, params, vel, force, geom, zr, vr, dydt, aux, u_guess):
    # zr, vr are row views of the half-step input: one view per stage, not per corner.
    if model == MODEL_FULL:
        model_full.rhs(y, params, vel, force, geom, zr, vr, dydt, aux, u_guess)
    else:
        model_quarter.rhs(y, params, vel, force, zr, vr, dydt, aux, u_guess)


@njit(cache=True, nogil=True)
def rk4_chunk(model, y, params, vel, force, geom, zr_half, vr_half, dt, decim,
              acc_out, truth_out):
    """Advance y in place by n = acc_out.shape[0] steps of dt.

    zr_half, vr_half: (2n + 1, nc) road elevation and rate at half steps.
    acc_out: (n, nc, 2) body and wheel acceleration (m/s^2, no gravity) at each t_n.
    truth_out: (n // decim, nc, N_AUX) corner outputs at every decim-th step.
    """
    n = acc_out.shape[0]
    nc = params.shape[0]
    ns = y.shape[0]
    k1 = np.empty(ns)
    k2 = np.empty(ns)
    k3 = np.empty(ns)
    k4 = np.empty(ns)
    yt = np.empty(ns)
    aux = np.empty((nc, cn.N_AUX))
    scratch = np.empty((nc, cn.N_AUX))
    half = 0.5 * dt
    ug = np.zeros(nc)  # damper-velocity guesses for the top-mount solve
    for step in range(n):
        j = 2 * step
        _rhs(model, y, params, vel, force, geom, zr_half[j], vr_half[j], k1, aux, ug)
        for i in range(nc):
            acc_out[step, i, 0] = aux[i, cn.A_ACC_S]
            acc_out[step, i, 1] = aux[i, cn.A_ACC_U]
        if step % decim == 0:
            truth_out[step // decim] = aux
        for m in range(ns):
            yt[m] = y[m] + half * k1[m]
        _rhs(model, yt, params, vel, force, geom, zr_half[j + 1], vr_half[j + 1], k2,
             scratch, ug)
        for m in range(ns):
            yt[m] = y[m] + half * k2[m]
        _rhs(model, yt, params, vel, force, geom, zr_half[j + 1], vr_half[j + 1], k3,
             scratch, ug)
        for m in range(ns):
            yt[m] = y[m] + dt * k3[m]
        _rhs(model, yt, params, vel, force, geom, zr_half[j + 2], vr_half[j + 2], k4,
             scratch, ug)
        for m in range(ns):
            y[m] += dt * (k1[m] + 2.0 * k2[m] + 2.0 * k3[m] + k4[m]) / 6.0


@njit(cache=True, nogil=True)
def accelerations(model, y, params, vel, force, geom, zr, vr):
    """dy/dt and the aux outputs at one state (used by the static solver and tests)."""
    nc = params.shape[0]
    dydt = np.empty(y.shape[0])
    aux = np.empty((nc, cn.N_AUX))
    _rhs(model, y, params, vel, force, geom, zr, vr, dydt, aux, np.zeros(nc))
    return dydt, aux
