"""Independent quarter cars: the right-hand side of n corner models (validation model).

State per corner i (6 values at 6*i): zs, vs, zu, vu, z_node, dissipated energy.
"""

from __future__ import annotations

from numba import njit

from plant import corner as cn
from plant.params import GRAVITY_MPS2

N_STATE_PER_CORNER = 6


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def rhs(y, params, vel, force, slope, zr, vr, jj, dydt, aux, u_guess, seg):
    """dy/dt for all corners; fills aux[i, :] with the corner's outputs.

    zr[jj], vr[jj]: road elevation and rate under each corner. u_guess[i] seeds the
    top-mount solve and receives the damper velocity, seg[i] likewise the curve segment.
    """
    nc = params.shape[0]
    for i in range(nc):
        o = N_STATE_PER_CORNER * i
        zs = y[o]
        vs = y[o + 1]
        zu = y[o + 2]
        vu = y[o + 3]
        zn = y[o + 4]
        fb, fw, dzn, u, fd, ft, fbs, fsp, pd, sg = cn.corner_forces(
            params, vel, force, slope, i, zs, vs, zu, vu, zn, zr[jj, i], vr[jj, i],
            u_guess[i], seg[i])
        u_guess[i] = u
        seg[i] = sg
        acc_s = fb / params[i, cn.MS_ACTUAL] - GRAVITY_MPS2
        acc_u = fw / params[i, cn.MUS]
        dydt[o] = vs
        dydt[o + 1] = acc_s
        dydt[o + 2] = vu
        dydt[o + 3] = acc_u
        dydt[o + 4] = dzn
        dydt[o + 5] = pd
        aux[i, cn.A_ZS] = zs
        aux[i, cn.A_VS] = vs
        aux[i, cn.A_ZU] = zu
        aux[i, cn.A_VU] = vu
        aux[i, cn.A_ACC_S] = acc_s
        aux[i, cn.A_ACC_U] = acc_u
        aux[i, cn.A_U] = u
        aux[i, cn.A_FD] = fd
        aux[i, cn.A_FT] = ft
        aux[i, cn.A_FB] = fbs
        aux[i, cn.A_ZN] = zn
        aux[i, cn.A_E] = y[o + 5]
        aux[i, cn.A_FS] = fsp
        aux[i, cn.A_ZR] = zr[jj, i]
        aux[i, cn.A_FBODY] = fb
        aux[i, cn.A_FWHEEL] = fw
