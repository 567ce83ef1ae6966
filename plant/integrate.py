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


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _rhs(model, y, params, vel, force, geom, zr, vr, jj, dydt, aux, u_guess):
    # The road input is row jj of zr, vr (indexed, not sliced: views cost refcounts).
    if model == MODEL_FULL:
        model_full.rhs(y, params, vel, force, geom, zr, vr, jj, dydt, aux, u_guess)
    else:
        model_quarter.rhs(y, params, vel, force, zr, vr, jj, dydt, aux, u_guess)


@njit(cache=True, nogil=True, error_model="numpy")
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
    yt = np.empty(ns)
    aux = np.empty((nc, cn.N_AUX))
    scratch = np.empty((nc, cn.N_AUX))
    ug = np.zeros(nc)  # damper-velocity guesses for the top-mount solve
    ksum = np.empty(ns)
    # One rhs call site (the model is inlined into it), the four stages in a loop.
    for step in range(n):
        j = 2 * step
        for m in range(ns):
            yt[m] = y[m]
        for stage in range(4):
            jj = j + (stage + 1) // 2  # input at t, t + dt/2, t + dt/2, t + dt
            out = aux if stage == 0 else scratch
            _rhs(model, yt, params, vel, force, geom, zr_half, vr_half, jj, k1, out, ug)
            if stage == 0:
                for i in range(nc):
                    acc_out[step, i, 0] = aux[i, cn.A_ACC_S]
                    acc_out[step, i, 1] = aux[i, cn.A_ACC_U]
                if step % decim == 0:
                    truth_out[step // decim] = aux
                for m in range(ns):
                    ksum[m] = k1[m]
                    yt[m] = y[m] + 0.5 * dt * k1[m]
            elif stage < 3:
                for m in range(ns):
                    ksum[m] += 2.0 * k1[m]
                    yt[m] = y[m] + (0.5 * dt if stage == 1 else dt) * k1[m]
            else:
                for m in range(ns):
                    y[m] += dt * (ksum[m] + k1[m]) / 6.0


def accelerations(model, y, params, vel, force, geom, zr, vr):
    """Body and wheel accelerations (nc, 2) and aux outputs (nc, N_AUX) at state y.

    One RK4 step of zero length: it evaluates the model once without moving the state,
    so the model code is compiled only once (inside rk4_chunk).
    """
    nc = params.shape[0]
    acc = np.empty((1, nc, 2))
    aux = np.empty((1, nc, cn.N_AUX))
    road = np.ascontiguousarray(np.broadcast_to(np.asarray(zr, dtype=np.float64), (3, nc)))
    rate = np.ascontiguousarray(np.broadcast_to(np.asarray(vr, dtype=np.float64), (3, nc)))
    rk4_chunk(model, y.copy(), params, vel, force, geom, road, rate, 0.0, 1, acc, aux)
    return acc[0], aux[0]
