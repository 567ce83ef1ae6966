"""Forces in one suspension corner: spring, damper + friction via the top mount, bumpstop,
tyre. Shared by both vehicle models. Pure functions of the corner's state.

Coordinates: heights (m, up positive) relative to the static configuration at the *design*
load on a flat road at zero elevation. Spring and tyre preloads are those of the design
load, so a different load settles elsewhere (found by `plant.statics`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from plant import bumpstop as bs
from plant.damper import damper_force_pre, friction_force_slope
from plant.params import GRAVITY_MPS2, CornerParams, FrictionParams, TopMountParams
from plant.topmount import solve_fast
from plant.tyre import tyre_force

# Packed per-corner parameter row.
(MS_DESIGN, MUS, KS, KT, CT, SPRING_PRELOAD, TYRE_PRELOAD, TM_ON, K_TM, C_TM,
 FRICTION_N, FRICTION_V0, BUMPSTOP_ON, MS_ACTUAL) = range(14)
BS0 = 14
N_PARAMS = BS0 + bs.N_FIELDS

# Auxiliary outputs of one corner evaluation (columns of the aux array).
(A_ZS, A_VS, A_ZU, A_VU, A_ACC_S, A_ACC_U, A_U, A_FD, A_FT, A_FB, A_ZN, A_E, A_FS,
 A_ZR, A_FBODY, A_FWHEEL) = range(16)
N_AUX = 16


def pack(corner: CornerParams, ms_actual_kg: float, topmount: TopMountParams | None,
         friction: FrictionParams, bumpstop_on: bool) -> np.ndarray:
    p = np.zeros(N_PARAMS)
    p[MS_DESIGN] = corner.ms_kg
    p[MUS] = corner.mus_kg
    p[KS] = corner.ks_n_per_m
    p[KT] = corner.kt_n_per_m
    p[CT] = corner.ct_ns_per_m
    p[SPRING_PRELOAD] = corner.ms_kg * GRAVITY_MPS2
    p[TYRE_PRELOAD] = (corner.ms_kg + corner.mus_kg) * GRAVITY_MPS2
    p[TM_ON] = 1.0 if topmount is not None else 0.0
    if topmount is not None:
        p[K_TM] = topmount.k_n_per_m
        p[C_TM] = topmount.c_ns_per_m
    p[FRICTION_N] = friction.force_n
    p[FRICTION_V0] = friction.smoothing_mps
    p[BUMPSTOP_ON] = 1.0 if bumpstop_on else 0.0
    p[MS_ACTUAL] = ms_actual_kg
    p[BS0:] = bs.pack(corner.bumpstop)
    return p


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def corner_forces(p, vel, force, slope, i, zs, vs, zu, vu, zn, zr, vr, u_guess, seg):
    """Forces of corner i (row i of p, vel, force).

    Returns (f_body, f_wheel, dzn, u, f_damper, f_tyre, f_bump, f_spring, p_diss, seg):
    f_body upward on the body at the strut top (no gravity), f_wheel upward on the wheel
    (with its weight), dzn the node velocity, u the damper velocity (> 0 extension),
    f_damper damper + friction force (> 0 tension), p_diss the dissipated power (W),
    seg the damper curve segment of u. u_guess and seg (the previous segment) only seed
    the top-mount solve and the curve search; slope holds the curves' segment slopes.
    """
    f_spring = p[i, SPRING_PRELOAD] - p[i, KS] * (zs - zu)
    x = zu - zs
    xdot = vu - vs
    f_bump = 0.0
    p_diss = 0.0
    if p[i, BUMPSTOP_ON] != 0.0:
        f_bump, f_bump_el = bs.bumpstop_force(x, xdot, p, i, BS0)
        p_diss += (f_bump - f_bump_el) * xdot
    fn = p[i, FRICTION_N]
    v0 = p[i, FRICTION_V0]
    if p[i, TM_ON] != 0.0:
        k = p[i, K_TM]
        c = p[i, C_TM]
        u, seg = solve_fast(k * (zs - zn), vs - vu, c, vel, force, slope, i, fn, v0, u_guess,
                            seg)
        vn = vu + u
        f_damper = k * (zs - zn) + c * (vs - vn)
        p_diss += c * (vs - vn) * (vs - vn)
        dzn = vn
    else:
        u = vs - vu
        fd, _, seg = damper_force_pre(u, vel, force, slope, i, seg)
        ff, _ = friction_force_slope(u, fn, v0)
        f_damper = fd + ff
        dzn = vs
    p_diss += f_damper * u
    defl = zr - zu
    rate = vr - vu
    f_tyre = tyre_force(p[i, TYRE_PRELOAD], defl, rate, p[i, KT], p[i, CT])
    f_el = p[i, TYRE_PRELOAD] + p[i, KT] * defl
    if f_el < 0.0:
        f_el = 0.0
    p_diss += (f_tyre - f_el) * rate
    f_body = f_spring + f_bump - f_damper
    f_wheel = -f_spring - f_bump + f_damper + f_tyre - p[i, MUS] * GRAVITY_MPS2
    return f_body, f_wheel, dzn, u, f_damper, f_tyre, f_bump, f_spring, p_diss, seg
