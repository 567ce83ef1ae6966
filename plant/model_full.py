"""Full vehicle: a rigid body in heave, pitch and roll on four corners with anti-roll bars.

Body state (6): heave z at the centre of gravity, vz, pitch theta (nose up > 0), its rate,
roll phi (left side up > 0), its rate. Then per corner i (4 values at 6 + 4*i):
z_wheel, v_wheel, z_node, dissipated energy. Corner order FL, FR, RL, RR.
Small-angle kinematics: the strut top of corner i is at z + x_i*theta + y_i*phi, with x_i
forward and y_i to the left of the centre of gravity.
"""

from __future__ import annotations

from numba import njit

from plant import corner as cn
from plant.params import GRAVITY_MPS2

N_BODY = 6
N_STATE_PER_CORNER = 4
# Packed geometry: mass, Iyy, Ixx, x[4], y[4], arb front, arb rear, then the ARB's
# dissipation-free energy is not tracked (it is a spring).
G_MASS, G_IYY, G_IXX, G_X0, G_Y0, G_ARB_F, G_ARB_R = 0, 1, 2, 3, 7, 11, 12
N_GEOM = 13


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def rhs(y, params, vel, force, slope, geom, zr, vr, jj, dydt, aux, u_guess, seg):
    """dy/dt of the full vehicle; fills aux[i, :] for each corner."""
    z = y[0]
    vz = y[1]
    th = y[2]
    wth = y[3]
    ph = y[4]
    wph = y[5]
    # Per-corner scratch lives in aux (columns written below) to avoid allocations.
    for i in range(4):
        xi = geom[G_X0 + i]
        yi = geom[G_Y0 + i]
        zs = z + xi * th + yi * ph
        vs = vz + xi * wth + yi * wph
        o = N_BODY + N_STATE_PER_CORNER * i
        zu = y[o]
        vu = y[o + 1]
        zn = y[o + 2]
        fb, fw, dzn, u, fd, ft, fbs, fsp, pd, sg = cn.corner_forces(
            params, vel, force, slope, i, zs, vs, zu, vu, zn, zr[jj, i], vr[jj, i],
            u_guess[i], seg[i])
        u_guess[i] = u
        seg[i] = sg
        aux[i, cn.A_FBODY] = fb
        aux[i, cn.A_FWHEEL] = fw
        dydt[o] = vu
        dydt[o + 2] = dzn
        dydt[o + 3] = pd
        aux[i, cn.A_ZS] = zs
        aux[i, cn.A_VS] = vs
        aux[i, cn.A_ZU] = zu
        aux[i, cn.A_VU] = vu
        aux[i, cn.A_U] = u
        aux[i, cn.A_FD] = fd
        aux[i, cn.A_FT] = ft
        aux[i, cn.A_FB] = fbs
        aux[i, cn.A_ZN] = zn
        aux[i, cn.A_E] = y[o + 3]
        aux[i, cn.A_FS] = fsp
        aux[i, cn.A_ZR] = zr[jj, i]
    # Anti-roll bars: force k*(d_left - d_right) on the left wheel (up), opposite on the
    # left body, mirrored on the right; d = zs - zu is suspension extension.
    for axle in range(2):
        left = 2 * axle
        right = left + 1
        k = geom[G_ARB_F + axle]
        d_l = aux[left, cn.A_ZS] - aux[left, cn.A_ZU]
        d_r = aux[right, cn.A_ZS] - aux[right, cn.A_ZU]
        f = k * (d_l - d_r)
        aux[left, cn.A_FBODY] -= f
        aux[left, cn.A_FWHEEL] += f
        aux[right, cn.A_FBODY] += f
        aux[right, cn.A_FWHEEL] -= f
    m = geom[G_MASS]
    fz = 0.0
    my = 0.0
    mx = 0.0
    for i in range(4):
        fb = aux[i, cn.A_FBODY]
        fz += fb
        my += geom[G_X0 + i] * fb
        mx += geom[G_Y0 + i] * fb
    az = fz / m - GRAVITY_MPS2
    ath = my / geom[G_IYY]
    aph = mx / geom[G_IXX]
    dydt[0] = vz
    dydt[1] = az
    dydt[2] = wth
    dydt[3] = ath
    dydt[4] = wph
    dydt[5] = aph
    for i in range(4):
        o = N_BODY + N_STATE_PER_CORNER * i
        acc_u = aux[i, cn.A_FWHEEL] / params[i, cn.MUS]
        dydt[o + 1] = acc_u
        aux[i, cn.A_ACC_U] = acc_u
        aux[i, cn.A_ACC_S] = az + geom[G_X0 + i] * ath + geom[G_Y0 + i] * aph
