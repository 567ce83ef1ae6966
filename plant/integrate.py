"""Fixed-step classical Runge-Kutta (RK4) over a chunk of precomputed road input.

The road is sampled at half steps (index 2n at t_n, 2n+1 at t_n + dt/2), which is what
RK4's stages need. The accelerations recorded for step n are those of stage 1, i.e. the
exact model accelerations at t_n, so the sensor input is the model's own output at the
integration rate. See docs/plant.md for why RK4 at 0.5 ms.
"""

from __future__ import annotations

import numpy as np
from numba import njit, types
from numba.extending import intrinsic

from plant import corner as cn
from plant import model_full, model_quarter
from plant.damper import N_POINTS

MODEL_QUARTER = 0
MODEL_FULL = 1


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _rhs(model, y, params, vel, force, slope, geom, zr, vr, jj, dydt, aux, u_guess, seg):
    # The road input is row jj of zr, vr (indexed, not sliced: views cost refcounts).
    if model == MODEL_FULL:
        model_full.rhs(y, params, vel, force, slope, geom, zr, vr, jj, dydt, aux, u_guess,
                       seg)
    else:
        model_quarter.rhs(y, params, vel, force, slope, zr, vr, jj, dydt, aux, u_guess, seg)


def new_solver_state(nc: int) -> tuple[np.ndarray, np.ndarray]:
    """Fresh top-mount solver guesses for rk4_chunk, at rest: (u_guess (nc,), seg (nc,))."""
    return np.zeros(nc), np.full(nc, N_POINTS // 2, dtype=np.int64)


@intrinsic
def _borrow(typingctx, arr):
    """A view of `arr` without a memory owner: passing it around costs no reference count.

    Only for arrays that outlive every use of the view (here: the arguments of _rk4, which
    its caller holds). Each array handed to an inlined function is otherwise increfed and
    decrefed per call with an atomic instruction, which cost two thirds of the kernel.
    """
    if not isinstance(arr, types.Array):
        return None

    def codegen(context, builder, sig, args):
        src = context.make_array(arr)(context, builder, args[0])
        dst = context.make_array(arr)(context, builder)
        dst.meminfo = context.get_constant_null(types.MemInfoPointer(types.voidptr))
        dst.parent = context.get_constant_null(types.pyobject)
        dst.nitems = src.nitems
        dst.itemsize = src.itemsize
        dst.data = src.data
        dst.shape = src.shape
        dst.strides = src.strides
        return dst._getvalue()

    return arr(arr), codegen


@njit(cache=True, nogil=True, error_model="numpy")
def rk4_chunk(model, y, params, vel, force, slope, geom, zr_half, vr_half, dt, decim,
              acc_out, truth_out, u_guess, seg):
    """Advance y in place by n = acc_out.shape[0] steps of dt.

    zr_half, vr_half: (2n + 1, nc) road elevation and rate at half steps.
    acc_out: (n, nc, 2) body and wheel acceleration (m/s^2, no gravity) at each t_n.
    truth_out: (n // decim, nc, N_AUX) corner outputs at every decim-th step.
    slope: damper.curve_slopes(vel, force). u_guess (nc,) and seg (nc,), the last damper
    velocity and curve segment of each corner, seed the top-mount solve and carry over
    from chunk to chunk (new_solver_state at the start), so a run in chunks repeats the
    single run bit for bit.
    """
    nc = params.shape[0]
    ns = y.shape[0]
    work = np.empty((3, ns))  # k, the stage state, the weighted sum of k
    aux = np.empty((2, nc, truth_out.shape[2]))  # stage 1 outputs, later stages' scratch
    _rk4(model, y, params, vel, force, slope, geom, zr_half, vr_half, dt, decim, acc_out,
         truth_out, u_guess, seg, work, aux)


@njit(cache=True, nogil=True, error_model="numpy")
def _rk4(model, y_, params_, vel_, force_, slope_, geom_, zr_, vr_, dt, decim, acc_out_,
         truth_out_, ug_, seg_, work_, aux_):
    # Every array is borrowed (see _borrow); rk4_chunk holds them for the whole call.
    y, params, vel, force, slope = (_borrow(y_), _borrow(params_), _borrow(vel_),
                                    _borrow(force_), _borrow(slope_))
    geom, zr_half, vr_half = _borrow(geom_), _borrow(zr_), _borrow(vr_)
    acc_out, truth_out, ug, seg = (_borrow(acc_out_), _borrow(truth_out_), _borrow(ug_),
                                   _borrow(seg_))
    work, aux3 = _borrow(work_), _borrow(aux_)
    k1 = work[0]
    yt = work[1]
    ksum = work[2]
    aux = aux3[0]
    scratch = aux3[1]
    n = acc_out.shape[0]
    nc = params.shape[0]
    ns = y.shape[0]
    naux = truth_out.shape[2]
    # One rhs call site (the model is inlined into it), the four stages in a loop.
    for step in range(n):
        j = 2 * step
        for m in range(ns):
            yt[m] = y[m]
        for stage in range(4):
            jj = j + (stage + 1) // 2  # input at t, t + dt/2, t + dt/2, t + dt
            out = aux if stage == 0 else scratch
            _rhs(model, yt, params, vel, force, slope, geom, zr_half, vr_half, jj, k1, out,
                 ug, seg)
            if stage == 0:
                for i in range(nc):
                    acc_out[step, i, 0] = aux[i, cn.A_ACC_S]
                    acc_out[step, i, 1] = aux[i, cn.A_ACC_U]
                if step % decim == 0:
                    row = step // decim
                    for i in range(nc):
                        for a in range(naux):
                            truth_out[row, i, a] = aux[i, a]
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


def accelerations(model, y, params, vel, force, slope, geom, zr, vr):
    """Body and wheel accelerations (nc, 2) and aux outputs (nc, N_AUX) at state y.

    One RK4 step of zero length: it evaluates the model once without moving the state,
    so the model code is compiled only once (inside rk4_chunk).
    """
    nc = params.shape[0]
    acc = np.empty((1, nc, 2))
    aux = np.empty((1, nc, cn.N_AUX))
    road = np.ascontiguousarray(np.broadcast_to(np.asarray(zr, dtype=np.float64), (3, nc)))
    rate = np.ascontiguousarray(np.broadcast_to(np.asarray(vr, dtype=np.float64), (3, nc)))
    u_guess, seg = new_solver_state(nc)
    rk4_chunk(model, y.copy(), params, vel, force, slope, geom, road, rate, 0.0, 1, acc, aux,
              u_guess, seg)
    return acc[0], aux[0]
