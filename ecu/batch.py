"""Batch form of `ecu.core.pipeline.EcuCore`: whole runs at once, bit-identical outputs.

The per-tick path of the core (sample hold, plausibility monitors, estimator filters,
integrators, regressors and normal equations, state machine, DTC manager, outputs) is
mirrored operation by operation in one numba kernel on int64 words. The once-per-second
solve is the streaming core's own `DamperEstimator._solve`, run on a `DamperEstimator`
whose state is loaded from and stored back to the kernel's arrays, and operation-cycle
starts are the streaming `DtcManager`'s own; so the window-end code is shared, not copied.

Where Python ints could outgrow 64 bits (they never wrap) the kernel is safe by bound, and
`BatchEcu` checks those bounds on the calibration before it runs (ValueError otherwise):
- biquad accumulator: sum |coeff| * 2**31 + rounding < 2**63;
- normal equations: reg_limit**2 * solve_period * 2**forget_shift (geometric bound of a
  forgotten sum) < 2**62;
- v**2 (v int32) <= 2**62; the velocity mean is bounded by |a_rel| * 2**vel_shift_final.
tests/test_ecu_batch.py compares every output of every tick with the streaming core.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from ecu.core.calibration import N_REGRESSORS, NE_DIAG_BITS, NE_SHIFT_MIN, Calibration
from ecu.core.dtc import DTC_TABLE, N_DTC, DtcManager
from ecu.core.estimator import N_TRI, DamperEstimator
from ecu.core.pipeline import EcuCore
from ecu.core.plausibility import PlausibilityParams
from ecu.core.ride_monitor import CHAIN_SHIFT, G2_Q16, X_SHIFT, RideMonitorParams

S64_MAX = (1 << 63) - 1
N_CORNERS = 4


@dataclass(frozen=True)
class BatchOutput:
    """Per tick (T rows) what `EcuCore.step` returned: corner status fields (T, 4),
    `dtc_status` (T, N_DTC) ISO 14229-1 bytes in `CoreOutput.dtc_codes` order, `amber_lamp` (T,)."""

    state: np.ndarray
    health_q15: np.ndarray
    confidence_halfpct: np.ndarray
    saturation_count: np.ndarray
    vrel_rms_q6_mmps: np.ndarray
    dtc_status: np.ndarray
    amber_lamp: np.ndarray


# --------------------------------------------------------------------------- kernel
@njit(cache=True, inline="always")
def _sat32(x, sat, c):
    if x > 0x7FFFFFFF:
        if sat[c] < 255:
            sat[c] += 1
        return 0x7FFFFFFF
    if x < -0x80000000:
        if sat[c] < 255:
            sat[c] += 1
        return -0x80000000
    return x


@njit(cache=True, inline="always")
def _biquad(x, st, co, shift, sat, c):
    # st = x1 x2 y1 y2; co = b0 b1 b2 -a1 -a2 (one stage); |acc| < 2**63 by the bound check
    x = _sat32(x, sat, c)
    acc = co[0] * x + co[1] * st[0] + co[2] * st[1] + co[3] * st[2] + co[4] * st[3]
    y = _sat32((acc + (1 << (shift - 1))) >> shift, sat, c)
    st[1] = st[0]
    st[0] = x
    st[3] = st[2]
    st[2] = y
    return y


@njit(cache=True, inline="always")
def _raise_to_load(h_q15, load_kg, ms_kg, st, c):
    """estimator._raise_to_load: h * load / ms (Q15 factor, rounded) when 0 < ms < load."""
    if not 0 < ms_kg < load_kg:
        return h_q15
    h_q15 = (h_q15 * _div_sat32(load_kg, ms_kg, 15, st, c, False) + (1 << 14)) >> 15
    return 65535 if h_q15 > 65535 else h_q15


@njit(cache=True, inline="always")
def _raise_share_to_load(h_q15, load_kg, ms_kg, share_q15, st, c):
    """estimator._raise_share_to_load: h * (1 + share * (load / ms - 1)) when 0 < ms < load."""
    if not 0 < ms_kg < load_kg:
        return h_q15
    f_q15 = _div_sat32(load_kg, ms_kg, 15, st, c, False)
    f_q15 = 32768 + ((share_q15 * (f_q15 - 32768) + (1 << 14)) >> 15)
    h_q15 = (h_q15 * f_q15 + (1 << 14)) >> 15
    return 65535 if h_q15 > 65535 else h_q15


@njit(cache=True, inline="always")
def _lower_to_load(h_q15, load_kg, ms_kg, st, c):
    """estimator._lower_to_load: h * load / ms (Q15 factor, rounded) when 0 < load < ms."""
    if not 0 < load_kg < ms_kg:
        return h_q15
    return (h_q15 * _div_sat32(load_kg, ms_kg, 15, st, c, False) + (1 << 14)) >> 15


@njit(cache=True, inline="always")
def _bush(x, st, j, cs, sat, c):
    """DamperEstimator._bush: the first-order Q30 section, state st[j] = x1, st[j+1] = y1."""
    y = _sat32((cs[24] * x + cs[25] * st[j] + cs[26] * st[j + 1] + (1 << 29)) >> 30, sat, c)
    st[j] = x
    st[j + 1] = y
    return y


@njit(cache=True, inline="always")
def _hp4(st, x, k, half, sat, c):
    i = 0
    while i < 8:
        y = st[i]
        y = y - ((y + half) >> k) + x - st[i + 1]
        y = _sat32(y, sat, c)
        st[i + 1] = x
        st[i] = y
        x = y
        i += 2
    return x


@njit(cache=True, inline="always")
def _report(i, r, ign, status, deb, failed, healing, aging, dcfg):
    # ecu.core.dtc.DtcManager.report / _qualified_failed; dcfg row: inc dec fth pth jd jdv
    # ju juv confirm wi
    if r == 0 or ign == 0:
        return
    pth = dcfg[i, 3]
    if r == 1 and deb[i] == pth and not status[i] & (0x01 | 0x40 | 0x10):
        return  # passed again: counter stays clamped, the bits are already clear (fast path)
    inc = dcfg[i, 0]
    dec = dcfg[i, 1]
    fth = dcfg[i, 2]
    cnt = deb[i]
    if r == 2:
        if dcfg[i, 6] and cnt < dcfg[i, 7]:
            cnt = dcfg[i, 7]
        cnt = cnt + inc
        if cnt > 0x7FFF:
            cnt = 0x7FFF
        if cnt > fth:
            cnt = fth
    elif r == 1:
        if dcfg[i, 4] and cnt > dcfg[i, 5]:
            cnt = dcfg[i, 5]
        cnt = cnt - dec
        if cnt < -0x8000:
            cnt = -0x8000
        if cnt < pth:
            cnt = pth
    elif r == 4:
        cnt = fth
    else:  # r == 3
        cnt = pth
    deb[i] = cnt
    if cnt >= fth:
        st = status[i]
        if not st & 0x02:
            failed[i] = failed[i] + 1 if failed[i] < 255 else 255
        st = (st | 0x01 | 0x02 | 0x04 | 0x20) & ~(0x40 | 0x10)
        if failed[i] >= dcfg[i, 8]:
            st |= 0x08
            if dcfg[i, 9]:
                st |= 0x80
        healing[i] = 0
        aging[i] = 0
        status[i] = st
    elif cnt <= pth:
        status[i] &= ~(0x01 | 0x40 | 0x10)


@njit(cache=True, inline="always")
def _damper_enabled(c, status, deb, need_complete):
    for kind in range(1, 9):  # SENSOR_KINDS
        i = kind * 4 + c
        st = status[i]
        if st & 0x03 or deb[i] > 0:
            return False
        if need_complete and st & 0x40:
            return False
    i = 9 * 4 + c  # LOAD: only while failing now
    return not (status[i] & 0x01 or deb[i] > 0)


# --------------------------------------------------------------------------- window end
# DamperEstimator._solve and ecu.core.linsolve on int64 words. The solve saturates every
# product and running sum to int64, so it is mirrored exactly (`_muls`, `_subq30`, `_shs`).
# Where a Python int could still leave int64 (a right-hand side at INT64_MIN), `flag[0]` is
# set, nothing is stored, and the caller runs the streaming Python code on the same state.


@njit(cache=True, inline="always")
def _hit(sat, c):
    if sat[c] < 255:
        sat[c] += 1


@njit(cache=True, inline="always")
def _rsr(x, n):
    """fixmath.rshift_round for 1 <= n <= 62 without the overflowing add."""
    return (x >> n) + ((x >> (n - 1)) & 1)


@njit(cache=True, inline="always")
def _mag(a):
    """|a| as uint64 (|INT64_MIN| = 2**63 fits)."""
    if a >= 0:
        return np.uint64(a)
    return np.uint64(-(a + 1)) + np.uint64(1)


_U63 = np.uint64(1 << 63)
_U63M1 = np.uint64(S64_MAX)


@njit(cache=True, inline="always")
def _muls(a, b, sat, c):
    """fixmath.mul_s64_sat: a * b saturated to int64 (counted), exact where it fits."""
    if a == 0 or b == 0:
        return np.int64(0)
    neg = (a < 0) != (b < 0)
    ua = _mag(a)
    ub = _mag(b)
    lim = _U63 if neg else _U63M1
    if ua > lim // ub:
        _hit(sat, c)
        return np.int64(-S64_MAX - 1) if neg else np.int64(S64_MAX)
    p = ua * ub
    if neg:
        return -np.int64(p - np.uint64(1)) - np.int64(1)
    return np.int64(p)


@njit(cache=True, inline="always")
def _subq30(acc, p, sat, c):
    """linsolve._sub_q30: acc - rshift_round(p, 30), saturated to int64 (counted)."""
    q = _rsr(p, 30)
    if q > 0 and acc < -S64_MAX - 1 + q:
        _hit(sat, c)
        return np.int64(-S64_MAX - 1)
    if q < 0 and acc > S64_MAX + q:
        _hit(sat, c)
        return np.int64(S64_MAX)
    return acc - q


@njit(cache=True)
def _shs(x, e, sat, c):
    """linsolve.shift_signed."""
    if e > 0:
        return _rsr(x, e) if e < 63 else 0
    if e < 0:
        n = -e
        if n < 63:
            if x > (S64_MAX >> n):
                _hit(sat, c)
                return S64_MAX
            if x < ((-S64_MAX - 1) >> n):
                _hit(sat, c)
                return -S64_MAX - 1
            return x << n
        if x > 1:
            _hit(sat, c)
            return S64_MAX
        if x < -2:
            _hit(sat, c)
            return -S64_MAX - 1
        return x * (1 << 62)
    return x


@njit(cache=True)
def _bitlen(x):
    b = 0
    while x:
        x >>= 1
        b += 1
    return b


@njit(cache=True)
def _udiv_frac(num, den, fb):
    dividend = num << fb
    if (dividend >> 32) >= den:
        return 0xFFFFFFFF
    rem = dividend >> 32
    quo = 0
    for i in range(32):
        bit = (dividend >> (31 - i)) & 1
        rem = (rem << 1) | bit
        quo <<= 1
        if rem >= den:
            rem -= den
            quo |= 1
    return quo


@njit(cache=True)
def _div_sat32(num, den, fb, sat, c, count):
    """fixmath.div_sat(num, den, fb, 32, counter if count else None)."""
    if den == 0:
        if num == 0:
            return 0
        if count:
            _hit(sat, c)
        return 0x7FFFFFFF if num > 0 else -0x80000000
    neg = (num < 0) != (den < 0)
    n_abs = -num if num < 0 else num
    d_abs = -den if den < 0 else den
    q2 = _udiv_frac(n_abs, d_abs, fb + 1)
    if q2 == 0xFFFFFFFF:
        if count:
            _hit(sat, c)
        return -0x80000000 if neg else 0x7FFFFFFF
    mag = (q2 + 1) >> 1
    r = -mag if neg else mag
    if r > 0x7FFFFFFF:
        if count:
            _hit(sat, c)
        return 0x7FFFFFFF
    if r < -0x80000000:
        if count:
            _hit(sat, c)
        return -0x80000000
    return r


@njit(cache=True)
def _ratio_q16(num, den, exp2, sat, c):
    """linsolve.ratio_q16."""
    if den == 0:
        _hit(sat, c)
        return 0
    s = 0
    while ((num >> s) >= (1 << 30) or (num >> s) < -(1 << 30) or (den >> s) >= (1 << 30)
           or (den >> s) < -(1 << 30)):
        s += 1
    n32 = num >> s
    d32 = den >> s
    if d32 == 0:
        _hit(sat, c)
        return 0
    fb = 16 + exp2
    if 0 <= fb <= 30:
        return _div_sat32(n32, d32, fb, sat, c, True)
    if fb > 30:
        q = _shs(_div_sat32(n32, d32, 30, sat, c, True), 30 - fb, sat, c)
    else:
        q = _shs(_div_sat32(n32, d32, 0, sat, c, True), -fb, sat, c)
    if q > 0x7FFFFFFF:
        _hit(sat, c)
        return 0x7FFFFFFF
    if q < -0x80000000:
        _hit(sat, c)
        return -0x80000000
    return q


@njit(cache=True)
def _recip(d):
    z = 33 - _bitlen(d)
    m = d << z if z >= 0 else d >> (-z)
    while m >= (1 << 31):
        m >>= 1
        z -= 1
    while m < (1 << 30):
        m <<= 1
        z += 1
    return _udiv_frac(1 << 30, m, 31), z


@njit(cache=True)
def _solve_normal(rr, ry, ridge, sat, c, flag, th, e):
    """linsolve.solve_normal_q30 (n = 10) into th, e; returns e_r."""
    n = 10
    idx = 0
    for i in range(n):
        rii = rr[idx]
        b = _bitlen(rii) if rii > 0 else 0
        e[i] = (b - 29) >> 1 if b > 0 else -15
        idx += n - i
    a = np.zeros((n, n), np.int64)
    idx = 0
    for i in range(n):
        for j in range(i, n):
            v = _shs(rr[idx], e[i] + e[j], sat, c)
            a[i, j] = v
            a[j, i] = v
            idx += 1
        v = a[i, i]
        if ridge > 0 and v > S64_MAX - ridge:
            _hit(sat, c)
            v = S64_MAX
        elif ridge < 0 and v < -S64_MAX - 1 - ridge:
            _hit(sat, c)
            v = -S64_MAX - 1
        else:
            v = v + ridge
        a[i, i] = v
    rmax = 0
    for i in range(n):
        t = _shs(ry[i], e[i], sat, c)
        if t == -S64_MAX - 1:
            flag[0] = 1
            return 0
        t = -t if t < 0 else t
        if t > rmax:
            rmax = t
    e_r = _bitlen(rmax) - 30 if rmax > 0 else 0
    bq = np.empty(n, np.int64)
    for i in range(n):
        bq[i] = _shs(_shs(ry[i], e[i], sat, c), e_r, sat, c)
    lo = np.zeros((n, n), np.int64)
    d = np.zeros(n, np.int64)
    rec_a = np.zeros(n, np.int64)
    z_a = np.zeros(n, np.int64)
    w = np.zeros((n, n), np.int64)
    for j in range(n):
        s = a[j, j]
        for k in range(j):
            s = _subq30(s, _muls(lo[j, k], w[j, k], sat, c), sat, c)
        if s < (ridge >> 1) or s <= 0:
            s = ridge if ridge > 0 else 1
        d[j] = s
        rec, z = _recip(s)
        rec_a[j] = rec
        z_a[j] = z
        for i in range(j + 1, n):
            t = a[i, j]
            for k in range(j):
                t = _subq30(t, _muls(lo[i, k], w[j, k], sat, c), sat, c)
            lo[i, j] = _shs(_muls(t, rec, sat, c), 31 - z, sat, c)
        for i in range(j + 1, n):
            w[i, j] = _rsr(_muls(lo[i, j], d[j], sat, c), 30)
    y = np.zeros(n, np.int64)
    for i in range(n):
        t = bq[i]
        for k in range(i):
            t = _subq30(t, _muls(lo[i, k], y[k], sat, c), sat, c)
        y[i] = t
    for i in range(n):
        yi = y[i]
        pre = 0
        while (yi >> pre) >= (1 << 32) or (yi >> pre) < -(1 << 32):
            pre += 1
        th[i] = _shs(_muls(yi >> pre, rec_a[i], sat, c), 31 - z_a[i] - pre, sat, c)
    for i in range(n - 1, -1, -1):
        t = th[i]
        for k in range(i + 1, n):
            t = _subq30(t, _muls(lo[k, i], th[k], sat, c), sat, c)
        th[i] = t
    return e_r


@njit(cache=True)
def _isqrt(x):
    res = 0
    bit = 1 << 62
    rem = x
    for _i in range(32):
        trial = res + bit
        res >>= 1
        if rem >= trial:
            rem -= trial
            res += bit
        bit >>= 2
    return res


@njit(cache=True, inline="always")
def _rh_at_nb(c4, c, limit, n_min, shift):
    """DamperEstimator._rh_settled_at on cnt4 rows 16 (rh_acc), 17 (rh_n), 19 (trusted)."""
    return c4[17, c] >= n_min and c4[19, c] != 0 and _rsr(c4[16, c], shift) >= limit


@njit(cache=True)
def _ride_nb(c4, c, r, k, cal_rem, nj, fade, fade_recip):
    """DamperEstimator._ride on cnt4 rows 16 (rh_acc) and 17 (rh_n); the jacking table in
    cal_rem rows 15-17 (sigma, force, slope; nj points) and 18 (raw per cN), the stop
    contact in row 13."""
    n = c4[17, c]
    sv = c4[11, c]
    j = 1
    while j < nj and cal_rem[15, j] <= sv:
        j += 1
    j -= 1
    f_cn = cal_rem[16, j] + (((sv - cal_rem[15, j]) * cal_rem[17, j]) >> 24)
    jack = (f_cn * cal_rem[18, c] + (1 << 15)) >> 16
    p = r if n == 0 else _rsr(c4[16, c], k)
    room = cal_rem[13, c] - p
    if room <= 0:
        jack = 0
    elif room < fade:
        jack = (jack * room * fade_recip + (1 << 15)) >> 16
    x = (r - jack) << k
    if n == 0:
        acc = x
    else:
        s = 1
        while s < k and (1 << s) <= n:
            s += 1
        acc = c4[16, c]
        acc += (x - acc + (1 << (s - 1))) >> s
    c4[16, c] = acc
    if n < 0xFFFF:
        c4[17, c] = n + 1


@njit(cache=True)
def _ride_load_nb(c4, c, cs, cal_rem):
    """DamperEstimator.ride_static_load_kg (cs 31-32: rh_min_samples rh_ema_shift, 36:
    rh_lr_max; cal_rem rows 5: ms_min, 7: ms_design, 11-14: kg per raw, stop kg per raw,
    contact, max)."""
    p = c ^ 1
    if c4[17, c] < cs[31] or c4[19, c] == 0 or c4[17, p] < cs[31] or c4[19, p] == 0:
        return 0
    k = cs[32]
    x = _rsr(c4[16, c], k)
    dx = x - _rsr(c4[16, p], k)
    if x >= cal_rem[14, c] or dx > cs[36] or -dx > cs[36]:
        return 0
    m = cal_rem[7, c] + ((x * cal_rem[11, c] + (1 << 15)) >> 16)
    d = x - cal_rem[13, c]
    if d > 0:
        m += (d * cal_rem[12, c] + (1 << 15)) >> 16
    if m < cal_rem[5, c] or m > 0x7FFF:
        return 0
    return m


@njit(cache=True, inline="always")
def _ride_load_trusted_nb(c4, c, m, cs, cal_rem):
    """DamperEstimator._ride_load_trusted (cs 35: rh_vs_est_min; cal_rem row 5: ms_min)."""
    ms = c4[8, c]
    if m and ms >= cal_rem[5, c] and (m << 15) < ms * cs[35]:
        return 0
    return m


@njit(cache=True)
def _renorm_nb(rr, ry, rsh, sat, c):
    """DamperEstimator._renormalise on one axle's words (rsh: 10 regressor shifts, y;
    saturations, which the bound rules out, would count at corner c)."""
    d = np.zeros(10, np.int64)
    t = 0
    for i in range(10):
        b = _bitlen(rr[t])
        if b > NE_DIAG_BITS:
            d[i] = (b - NE_DIAG_BITS + 1) >> 1
        elif b <= NE_DIAG_BITS - 2:
            d[i] = -((NE_DIAG_BITS - b) >> 1)
            if rsh[i] + d[i] < NE_SHIFT_MIN:
                d[i] = NE_SHIFT_MIN - rsh[i]
        t += 10 - i
    m = 0
    for i in range(10):
        v = ry[i]
        b = _bitlen(-v if v < 0 else v) - d[i]
        m = b if b > m else m
    ys = rsh[10]
    dy = 0
    if m > NE_DIAG_BITS:
        dy = m - NE_DIAG_BITS
    elif m < NE_DIAG_BITS - 2:
        dy = m - NE_DIAG_BITS + 1
        if ys + dy < NE_SHIFT_MIN:
            dy = NE_SHIFT_MIN - ys
    t = 0
    for i in range(10):
        for j in range(i, 10):
            rr[t] = _shs(rr[t], d[i] + d[j], sat, c)
            t += 1
        ry[i] = _shs(ry[i], d[i] + dy, sat, c)
        rsh[i] += d[i]
    rsh[10] = ys + dy


@njit(cache=True)
def _solve_nb(ax, rr, ry, rsh, cnt2, cnt4, vms, sat, cs, cal_rem, flag):
    """DamperEstimator._solve on copies; stores them only when no fallback was flagged.
    cs: forget_shift ridge period period_recip_q23 conf_data_q30 conf_spread_q30
    h_ema_shift conf_ticks_full, then per corner health_gain ms_gain ms_floor ms_worn_ref,
    the bush coefficients (24-26), per corner ms_worn_ref_stiff (27-30), the ride-height
    words (31-36: rh_min_samples rh_ema_shift rh_floor rh_ref rh_vs_est_min rh_lr_max),
    rh_ref_share (37), rough_stop_frac (38); cal_rem:
    the kernel's per-corner table (ms_min row 5, ms_design row 7, ride height rows 11-14)."""
    kf = cs[0]
    ridge = cs[1]
    period = cs[2]
    cl = 2 * ax
    cr = cl + 1
    flag[0] = 0
    rrf = rr[ax].copy()
    ryf = ry[ax].copy()
    rshf = rsh[ax].copy()
    c4 = cnt4.copy()
    st = sat.copy()
    for t in range(rrf.shape[0]):
        v = rrf[t]
        rrf[t] = v - _rsr(v, kf)
    for i in range(ryf.shape[0]):
        v = ryf[i]
        ryf[i] = v - _rsr(v, kf)
    _renorm_nb(rrf, ryf, rshf, st, cl)
    n_new = cnt2[0, ax]
    for c in (cl, cr):
        f_q15 = (c4[1, c] * cs[3]) >> 8
        c4[1, c] = 0
        c4[2, c] += (f_q15 - c4[2, c]) >> 3
    for c in (cl, cr):
        ms = vms[c]
        c4[11, c] = _isqrt(ms if ms > 0 else 0)
    if n_new == 0:
        for c in (cl, cr):
            dm = c4[9, c] - cal_rem[7, c]
            if dm > 0:
                c4[9, c] -= (dm + 7) >> 3
    elif cnt2[2, ax] >= period:
        th = np.zeros(10, np.int64)
        e = np.zeros(10, np.int64)
        e_r = _solve_normal(rrf, ryf, ridge, st, cl, flag, th, e)
        if flag[0]:
            return
        for i in range(10):
            e[i] += rshf[i]
        e_r += rshf[10]
        for side in range(2):
            c = cl + side
            ix = side
            idd = 2 + side
            if th[ix] <= 0:
                continue
            ratio = _ratio_q16(th[idd], th[ix], e[ix] - e[idd], st, c)
            hq = (ratio * cs[8 + c] + (1 << 16)) >> 17
            hq = 0 if hq < 0 else (65535 if hq > 65535 else hq)
            ms_q4 = _ratio_q16(cs[12 + c], th[ix], 30 + e[ix] - e_r - 28, st, c)
            ms_kg = (ms_q4 + 8) >> 4 if ms_q4 > 0 else 0
            ms_kg = ms_kg if ms_kg < 0x7FFF else 0x7FFF
            c4[8, c] = ms_kg
            ref = cs[20 + c] if ms_kg >= cal_rem[5, c] else cs[27 + c]
            floor = cs[16 + c]
            m_static = _ride_load_nb(c4, c, cs, cal_rem)
            m_rh = _ride_load_trusted_nb(c4, c, m_static, cs, cal_rem)
            if m_rh:
                floor = (m_rh * cs[33] + (1 << 14)) >> 15
                ref = (m_rh * cs[34] + (1 << 14)) >> 15
            elif _rh_at_nb(c4, c, cal_rem[13, c], cs[31], cs[32]) and ref < cs[27 + c]:
                ref = cs[27 + c]  # resting on the soft stop: the stiff reference
            if m_rh and c4[2, c] <= cs[38]:
                hw = _raise_share_to_load(hq, ref, ms_kg, cs[37], st, c)
            else:
                hw = _raise_to_load(hq, ref, ms_kg, st, c)
            hq = _raise_to_load(hq, floor, ms_kg, st, c)
            hq = _lower_to_load(hq, m_static, ms_kg, st, c)
            c4[3, c] = hq
            if c4[7, c] == 0:
                c4[9, c] = ms_kg
            else:
                c4[9, c] += (ms_kg - c4[9, c]) >> 3
            if c4[7, c] == 0:
                c4[4, c] = hq
                c4[5, c] = hw
            else:
                ke = cs[6]
                c4[5, c] += (hw - c4[5, c]) >> ke
                c4[4, c] += (hq - c4[4, c]) >> ke
                dev = hq - c4[4, c]
                dev = -dev if dev < 0 else dev
                c4[6, c] += (dev - c4[6, c]) >> 3
            if c4[7, c] < 0x7FFF:
                c4[7, c] += 1
            vt = cnt2[2, ax]
            vt = vt if vt < cs[7] else cs[7]
            data_q15 = (vt * cs[4]) >> 15
            sp = (c4[6, c] * cs[5]) >> 15
            sp_q15 = 32768 - sp if sp < 32768 else 0
            c4[10, c] = (data_q15 * sp_q15 * 200) >> 30
    rr[ax, :] = rrf
    ry[ax, :] = ryf
    rsh[ax, :] = rshf
    cnt2[0, ax] = 0
    cnt4[:, :] = c4
    sat[:] = st


@njit(cache=True, inline="always")
def _hp_cascade_nb(st, i0, n, x, k, half, sat):
    """RideMonitor's _hp_cascade on st[i0 .. i0 + n] (saturations counted in sat[1])."""
    prev_in = st[i0]
    st[i0] = x
    for j in range(i0 + 1, i0 + n + 1):
        y_old = st[j]
        y = _sat32(y_old - ((y_old + half) >> k) + x - prev_in, sat, 1)
        st[j] = y
        prev_in = y_old
        x = y
    return x


@njit(cache=True)
def _ride_monitor_nb(k, xs, ok_in, ride_in, fresh_in, cnt4, vrel_min, rp, rm, rmp, rmg, rrep,
                     rfr):
    """RideMonitor.step and EcuCore._ride_plausibility for tick k (held samples in xs rows
    0-1): reports into rrep, the estimator's fresh flags into rfr. rp: hp_shift lp_shift
    window_log2 warmup fresh_max_age x_min rho_min power_lo power_hi x_shift chain_shift
    g2_q16; rm per corner: X chain 0-6, R chain 7-13, held 14, age 15, n 16, sums 17-19;
    rmp: the verdict (0 untested, 1 passed, 2 failed); rmg: ticks, saturations."""
    kk = rp[0]
    half = 1 << (kk - 1)
    m = rp[1]
    mhalf = 1 << (m - 1)
    if rmg[0] < rp[3]:
        rmg[0] += 1
    warm = rmg[0] >= rp[3]
    for c in range(4):
        st = rm[c]
        rrep[c] = 0
        if fresh_in[k, c]:
            st[14] = ride_in[k, c]
            st[15] = 0
        elif st[15] < 255:
            st[15] += 1
        y2 = _hp_cascade_nb(st, 0, 2, (xs[1, c] - xs[0, c]) << rp[10], kk, half, rmg)
        i1 = st[3] - ((st[3] + half) >> kk) + y2
        i2 = st[4] - ((st[4] + half) >> kk) + i1
        if not (-0x80000000 <= i1 <= 0x7FFFFFFF and -0x80000000 <= i2 <= 0x7FFFFFFF):
            i1 = _sat32(i1, rmg, 1)
            i2 = _sat32(i2, rmg, 1)
        st[3] = i1
        st[4] = i2
        st[5] = st[5] + ((i2 - st[5] + mhalf) >> m)
        st[6] = st[6] + ((st[5] - st[6] + mhalf) >> m)
        x = st[6]
        r = _hp_cascade_nb(st, 7, 4, st[14] << rp[10], kk, half, rmg)
        st[12] = st[12] + ((r - st[12] + mhalf) >> m)
        st[13] = st[13] + ((st[12] - st[13] + mhalf) >> m)
        r = st[13] >> rp[10]
        usable = cnt4[0, c] == 0 and cnt4[11, c] >= vrel_min
        if warm and ok_in[k, c] and usable and st[15] <= rp[4]:
            xsv = x >> (rp[9] + rp[10])
            st[17] += xsv * xsv
            st[18] += r * r
            st[19] += xsv * r
            st[16] += 1
            if st[16] >= (1 << rp[2]):
                sxx = st[17]
                srr = st[18]
                sxr = st[19]
                st[16] = 0
                st[17] = 0
                st[18] = 0
                st[19] = 0
                if (sxx >> rp[2]) >= rp[5] * rp[5]:
                    top = sxx if sxx > srr else srr
                    while top >= (1 << 23):
                        top >>= 1
                        sxx >>= 1
                        srr >>= 1
                        sxr >>= 1
                    pr = srr * rp[11]
                    good = (sxr > 0 and (sxr * sxr) << 16 >= rp[6] * rp[6] * sxx * srr
                            and pr << 8 >= rp[7] * (sxx << 16)
                            and pr << 8 <= rp[8] * (sxx << 16))
                    rmp[c] = 1 if good else 2
                    rrep[c] = 1 if good else 2
        if rrep[c] == 2:  # DamperEstimator.forget_ride
            cnt4[16, c] = 0
            cnt4[17, c] = 0
            cnt4[18, c] = 0
        cnt4[19, c] = 1 if rmp[c] == 1 else 0  # DamperEstimator.ride_trusted
        rfr[c] = fresh_in[k, c] and rmp[c] != 2


@njit(cache=True)
def _kernel(k, phase, t_end, body_in, wheel_in, ok_in, ride_in, fresh_in,
            ci, cal_rem, co, sc, ps, sens, xs, cs, flag, rp, rm, rmp, rmg, rrep, rfr,
            xc, lpx, xh, prv, vdc, vhp, vhat, vms, bpr, bpf, lpr, lpf, bush, bpy, lpy, rr, ry,
            rsh, cnt2, cnt4, sat, status, deb, failed, healing, aging, dcfg, chan, frm,
            o_state, o_health, o_conf, o_sat, o_vrel, o_dtc, o_amber):
    """Step ticks k..t_end-1, starting inside tick k at `phase` (0 = start, 1 = after axle 0,
    2 = after axle 1). Returns (tick, axle) when an axle solve needs the streaming Python
    code (the caller runs it and resumes at phase axle + 1), (t_end, -1) when done."""
    (bp_shift, ins, lp_shift, vsh_final, gear_ticks, rx, rd, rf, ra, lim, fric_gain,
     period, warmup, holdoff_t, stop_holdoff_t, load_gate_min, stop_margin, clipw, clipb,
     vrel_min, vrel_shift, vrel_gain, worn, okq, conf_min, rough_hold_t, rough_stop_frac,
     need_complete) = (
        ci[0], ci[1], ci[2], ci[3], ci[4], ci[5], ci[6], ci[7], ci[8], ci[9], ci[10],
        ci[11], ci[12], ci[13], ci[14], ci[15], ci[16], ci[17], ci[18], ci[19], ci[20],
        ci[21], ci[22], ci[23], ci[24], ci[25], ci[26], ci[27])
    (lost_ticks, e2e_window, e2e_max_invalid, stuck_ticks, sat_level, level_log2,
     level_tol, clip_min, level_clip_log2) = (ps[0], ps[1], ps[2], ps[3], ps[4], ps[5], ps[6],
                                              ps[7], ps[8])
    kb = bp_shift
    half = 1 << (kb - 1)
    nrem = ci[28]
    flatc = ci[30]
    rough_worn_frac = ci[31]
    worn_rough = ci[32]
    nj = ci[33]
    jack_fade = ci[34]
    jack_fade_recip = ci[35]
    hinge_near = ci[36]
    hinge_q8x = ci[37]
    rh_min_n = cs[31]
    rh_shift = cs[32]
    phi = np.empty(10, np.int64)
    # cnt2 rows: n_acc, holdoff, valid_ticks; cnt4 rows: rough_hold, stop_ticks, stop_frac,
    # health, h_ema, hw_ema, spread, n_est, ms_est, ms_gate, conf, vrel_rms, verdict, state,
    # last_body, last_wheel, rh_acc, rh_n, rh_held, ride_trusted; sc: ticks, vshift
    # xs: scratch per corner rows: body, wheel, gate, stop, xr, dr, fr, ar; row 8 per axle:
    # the band-passed bumpstop hinge. bpy / lpy rows 0-1: axle body accel, 2-3: axle hinge
    while k < t_end:
        if phase == 0:
            # ---- EcuCore.step: hold the last valid sample
            for c in range(4):
                if ok_in[k, c]:
                    cnt4[14, c] = body_in[k, c]
                    cnt4[15, c] = wheel_in[k, c]
                xs[0, c] = cnt4[14, c]
                xs[1, c] = cnt4[15, c]
            # ---- PlausibilityBank.step (raw inputs); chan rows per corner*2+ch:
            # last_raw, run, level_sum, level_count, level_clipped; frm per corner: missing,
            # e2e_ticks, inv
            for c in range(4):
                if ok_in[k, c]:
                    for ch in range(2):
                        raw = body_in[k, c] if ch == 0 else wheel_in[k, c]
                        r = c * 2 + ch
                        if raw == chan[r, 0]:
                            if chan[r, 1] < 0xFFFF:
                                chan[r, 1] += 1
                        else:
                            chan[r, 1] = 0
                            chan[r, 0] = raw
            moving = 0
            for c in range(4):
                if ok_in[k, c]:
                    for ch in range(2):
                        if not (chan[c * 2 + ch, 1] + 1 >= stuck_ticks):
                            moving += 1
            for c in range(4):
                okc = ok_in[k, c]
                if okc:
                    frm[c, 0] = 0
                    lost = 1
                else:
                    if frm[c, 0] < 0xFFFF:
                        frm[c, 0] += 1
                    lost = 2 if frm[c, 0] >= lost_ticks else 0
                frm[c, 1] += 1
                if not okc:
                    frm[c, 2] += 1
                e2e = 0
                if frm[c, 1] >= e2e_window:
                    if frm[c, 2] < frm[c, 1]:
                        e2e = 2 if frm[c, 2] > e2e_max_invalid else 1
                    frm[c, 1] = 0
                    frm[c, 2] = 0
                sens[c, 0] = lost
                sens[c, 1] = e2e
                if not okc:
                    for j in range(2, 8):
                        sens[c, j] = 0
                    continue
                for ch in range(2):
                    raw = body_in[k, c] if ch == 0 else wheel_in[k, c]
                    r = c * 2 + ch
                    if chan[r, 1] + 1 >= stuck_ticks:
                        stk = 2 if moving > 0 else 0
                    else:
                        stk = 1
                    sens[c, 2 + 3 * ch] = stk
                    sens[c, 3 + 3 * ch] = 2 if (raw >= sat_level or raw <= -sat_level) else 1
                    chan[r, 2] += raw
                    chan[r, 3] += 1
                    mag = -raw if raw < 0 else raw
                    if (mag >= sat_level or (chan[r, 1] > 0 and mag >= clip_min)) \
                            and chan[r, 4] < 0xFFFF:
                        chan[r, 4] += 1
                    lv = 0
                    if chan[r, 3] >= (1 << level_log2):
                        mean = (chan[r, 2] + (1 << (level_log2 - 1))) >> level_log2
                        too_clipped = chan[r, 4] > (1 << (level_log2 - level_clip_log2))
                        chan[r, 2] = 0
                        chan[r, 3] = 0
                        chan[r, 4] = 0
                        if not too_clipped:
                            dev = mean - 2048
                            if dev < 0:
                                dev = -dev
                            lv = 2 if dev > level_tol else 1
                    sens[c, 4 + 3 * ch] = lv
            # ---- EcuCore._ride_plausibility (before the estimator, on its previous state)
            _ride_monitor_nb(k, xs, ok_in, ride_in, fresh_in, cnt4, vrel_min, rp, rm, rmp,
                             rmg, rrep, rfr)
            # ---- DamperEstimator.step: per corner
            sc[0] += 1
            ticks = sc[0]
            if sc[1] < vsh_final and ticks % gear_ticks == 0:
                sc[1] += 1
                for c in range(4):
                    v = vdc[c]
                    if v > (S64_MAX >> 1):
                        v = S64_MAX
                        if sat[c] < 255:
                            sat[c] += 1
                    elif v < -(S64_MAX >> 1) - 1:
                        v = -S64_MAX - 1
                        if sat[c] < 255:
                            sat[c] += 1
                    else:
                        v = v << 1
                    vdc[c] = v
            vk = sc[1]
            vhalf = 1 << (vk - 1)
            # bumpstop hinge per axle from the ride values held before this tick
            for ax in range(2):
                hin = 0
                for c in range(2 * ax, 2 * ax + 2):
                    if cnt4[17, c] >= rh_min_n and cnt4[19, c] != 0:
                        contact = cal_rem[13, c]
                        if contact - _rsr(cnt4[16, c], rh_shift) < hinge_near:
                            d = cnt4[18, c] - contact
                            if d > 0:
                                hin += d
                xs[8, ax] = _biquad(_hp4(bpy[2 + ax], hin * hinge_q8x, kb, half, sat, 2 * ax),
                                    lpy[2 + ax], co, lp_shift, sat, 2 * ax)
            for c in range(4):
                b = xs[0, c]
                w = xs[1, c]
                g = 0
                if not ok_in[k, c]:
                    g = 1
                flat = ok_in[k, c] and (
                    (w == prv[c, 1] and (w >= flatc or w <= -flatc))
                    or (b == prv[c, 0] and (b >= flatc or b <= -flatc)))
                prv[c, 0] = b
                prv[c, 1] = w
                if w >= clipw or w <= -clipw or b >= clipb or b <= -clipb or flat:
                    g = 1
                    cnt4[0, c] = rough_hold_t
                elif cnt4[0, c]:
                    cnt4[0, c] -= 1
                xs[2, c] = g
                a = (w - b) << ins
                st0 = xc[c, 0]
                y1 = st0 - ((st0 + half) >> kb) + a - xc[c, 1]
                xc[c, 1] = a
                y2 = xc[c, 2] - ((xc[c, 2] + half) >> kb) + y1 - xc[c, 3]
                xc[c, 3] = y1
                i1 = xc[c, 4] - ((xc[c, 4] + half) >> kb) + y2
                i2 = xc[c, 5] - ((xc[c, 5] + half) >> kb) + i1
                y1 = _sat32(y1, sat, c)
                y2 = _sat32(y2, sat, c)
                i1 = _sat32(i1, sat, c)
                i2 = _sat32(i2, sat, c)
                xc[c, 0] = y1
                xc[c, 2] = y2
                xc[c, 4] = i1
                xc[c, 5] = i2
                x0 = _biquad(i2, lpx[c], co, lp_shift, sat, c)
                x1 = xh[c, 0]
                x2 = xh[c, 1]
                xh[c, 1] = x1
                xh[c, 0] = x0
                xs[4, c] = x1
                vrc = (x0 - x2) >> 1
                xs[7, c] = x0 - 2 * x1 + x2
                dcacc = vdc[c]
                dcacc = dcacc + a - ((dcacc + vhalf) >> vk)
                vdc[c] = dcacc
                ahp = a - ((dcacc + vhalf) >> vk)
                v = vhat[c]
                v = v - ((v + vhalf) >> vk) + ((ahp + vhp[c]) >> 1)
                vhp[c] = ahp
                v = _sat32(v, sat, c)
                vhat[c] = v
                ms = vms[c]
                vms[c] = ms + ((v * v - ms) >> vrel_shift)
                if rfr[c]:
                    cnt4[18, c] = ride_in[k, c]
                if rfr[c] and cnt4[11, c] >= vrel_min:
                    _ride_nb(cnt4, c, ride_in[k, c], cs[32], cal_rem, nj, jack_fade,
                             jack_fade_recip)
                stat = 0
                if cnt4[7, c] >= load_gate_min:
                    dm = cnt4[9, c] - cal_rem[7, c]
                    if dm > 0:
                        stat = dm * cal_rem[8, c]
                xs[3, c] = 0
                if x0 + stat > cal_rem[9, c] - stop_margin:
                    xs[3, c] = 1
                    cnt4[1, c] += 1
                if v >= 0:
                    av = v
                    vrow = 1
                    srow = 3
                else:
                    av = -v
                    vrow = 2
                    srow = 4
                j = 1
                while j < nrem and cal_rem[0, j] <= av:
                    j += 1
                j -= 1
                rv = cal_rem[vrow, j] + (((av - cal_rem[0, j]) * cal_rem[srow, j]) >> 16)
                if v < 0:
                    rv = -rv
                rbp = _biquad(_hp4(bpr[c], rv, kb, half, sat, c), lpr[c], co, lp_shift, sat, c)
                fv = (v * fric_gain) >> 16
                if fv > 16384:
                    fv = 16384
                elif fv < -16384:
                    fv = -16384
                fbp = _biquad(_hp4(bpf[c], fv, kb, half, sat, c), lpf[c], co, lp_shift, sat, c)
                # top-mount bush lead-lag on the damper and friction regressors (Q30)
                xs[5, c] = _bush(_sat32(vrc + rbp, sat, c), bush[c], 0, cs, sat, c)
                xs[6, c] = _bush(fbp, bush[c], 2, cs, sat, c)
            ax0 = 0
        else:
            ax0 = phase
        # ---- axles
        ticks = sc[0]
        for ax in range(ax0, 2):
            if ax == 0:
                cl, cr, ol, orr = 0, 1, 2, 3
            else:
                cl, cr, ol, orr = 2, 3, 0, 1
            yb = ((xs[0, cl] + xs[0, cr]) << ins) >> 1
            yv = _biquad(_hp4(bpy[ax], yb, kb, half, sat, cl), lpy[ax], co, lp_shift, sat, cl)
            if xs[2, cl] or xs[2, cr]:
                if cnt2[1, ax] < holdoff_t:
                    cnt2[1, ax] = holdoff_t
            elif xs[3, cl] or xs[3, cr]:
                if cnt2[1, ax] < stop_holdoff_t:
                    cnt2[1, ax] = stop_holdoff_t
            if cnt2[1, ax] > 0:
                cnt2[1, ax] -= 1
            else:
                phi[0] = xs[4, cl] >> rx
                phi[1] = xs[4, cr] >> rx
                phi[2] = xs[5, cl] >> rd
                phi[3] = xs[5, cr] >> rd
                phi[4] = xs[6, cl] >> rf
                phi[5] = xs[6, cr] >> rf
                phi[6] = xs[7, cl] >> ra
                phi[7] = xs[7, cr] >> ra
                phi[8] = ((xs[4, ol] + xs[4, orr]) >> (rx + 1)) + (
                    (((xs[5, ol] + xs[5, orr]) >> (rd + 1)) * ci[38 + ax]) >> 16)
                phi[9] = xs[8, ax] >> rx
                for i in range(10):
                    p = phi[i]
                    if p > lim or p < -lim:
                        phi[i] = lim if p > 0 else -lim
                        if sat[cl] < 255:
                            sat[cl] += 1
                if yv > lim or yv < -lim:
                    yv = lim if yv > 0 else -lim
                    if sat[cl] < 255:
                        sat[cl] += 1
                t = 0
                ys = rsh[ax, 10]
                for i in range(10):
                    p = phi[i]
                    si = rsh[ax, i]
                    sh = si + ys
                    ry[ax, i] += (p * yv + (1 << (sh - 1))) >> sh
                    for jj in range(i, 10):
                        sh = si + rsh[ax, jj]
                        rr[ax, t] += (p * phi[jj] + (1 << (sh - 1))) >> sh
                        t += 1
                cnt2[0, ax] += 1
                if cnt2[2, ax] < 0x7FFFFFFF:
                    cnt2[2, ax] += 1
            if ticks % period == ax * (period >> 1):
                if ci[29]:  # python_solve: every window end through the streaming code
                    return k, ax
                _solve_nb(ax, rr, ry, rsh, cnt2, cnt4, vms, sat, cs, cal_rem, flag)
                if flag[0]:  # leaves int64 somewhere: the caller runs the Python solve
                    return k, ax
        # ---- DamperEstimator._update_states
        for c in range(4):
            rough = cnt4[0, c] != 0 or cnt4[2, c] > rough_stop_frac
            load_out = cnt4[7, c] != 0 and (cnt4[8, c] < cal_rem[10, c]
                                            or cnt4[8, c] > cal_rem[6, c])
            if ticks < warmup:
                s = 0
            elif rough:  # WORN against worn_rough below rough_worn_frac (no clip), else none
                s = 5
                if (cnt4[0, c] == 0 and cnt4[2, c] <= rough_worn_frac and not load_out
                        and cnt4[11, c] >= vrel_min and cnt4[10, c] >= conf_min
                        and cnt4[4, c] < worn_rough and cnt4[5, c] < worn_rough):
                    s = 3
            elif load_out:
                s = 7
            elif cnt4[11, c] < vrel_min:
                s = 4
            elif cnt4[10, c] < conf_min:
                s = 1
            else:
                h = cnt4[4, c]
                vd = cnt4[12, c]
                if h < worn and cnt4[5, c] < worn:
                    vd = 3
                elif h > okq:
                    vd = 2
                elif vd != 2 and vd != 3:
                    vd = 2
                elif vd == 3 and cnt4[5, c] > okq:
                    vd = 2
                cnt4[12, c] = vd
                s = vd
                if vd != 3 and (cnt4[8, c] < cal_rem[5, c]
                                or _rh_at_nb(cnt4, c, cal_rem[14, c], rh_min_n, rh_shift)):
                    s = 7  # stiffened, or at its stop (ride mean >= rh_max): WORN or none
            cnt4[13, c] = s
        # ---- EcuCore.step: window-end reports, DTC manager, outputs
        window_end = ticks % period == 0
        ign = 1
        for c in range(4):
            for kk in range(8):
                r = sens[c, kk]
                i = (kk + 1) * 4 + c
                if r == 0 or (r == 1 and deb[i] == dcfg[i, 3] and not status[i] & 0x51):
                    continue  # not complete, or passed again (no change: _report fast path)
                _report(i, r, ign, status, deb, failed, healing, aging, dcfg)
            if window_end and cnt4[7, c]:
                ld = 1  # DamperEstimator.load_implausible
                if cnt4[13, c] == 7:
                    m_rh = _ride_load_trusted_nb(cnt4, c, _ride_load_nb(cnt4, c, cs, cal_rem),
                                                 cs, cal_rem)
                    if not (m_rh and m_rh <= cal_rem[6, c]) and (
                            cnt4[8, c] < cal_rem[10, c] or cnt4[8, c] > cal_rem[6, c]
                            or not _rh_at_nb(cnt4, c, cal_rem[14, c], rh_min_n, rh_shift)):
                        ld = 2
                _report(36 + c, ld, ign, status, deb, failed, healing, aging, dcfg)
            if rrep[c]:
                _report(40 + c, rrep[c], ign, status, deb, failed, healing, aging, dcfg)
        if window_end:
            for c in range(4):
                s = cnt4[13, c]
                dmp = 2 if s == 3 else (1 if s == 2 else 0)
                if dmp and _damper_enabled(c, status, deb, need_complete):
                    _report(c, dmp, ign, status, deb, failed, healing, aging, dcfg)
        amber = False
        for i in range(status.shape[0]):
            o_dtc[k, i] = status[i]
            if status[i] & 0x80:
                amber = True
        o_amber[k] = amber
        for c in range(4):
            s = cnt4[13, c]
            if s != 7 and not _damper_enabled(c, status, deb, need_complete):
                failing = False
                for kind in range(1, 9):
                    if status[kind * 4 + c] & 0x01:
                        failing = True
                if failing:
                    s = 6
            o_state[k, c] = s
            h = cnt4[4, c]
            o_health[k, c] = 0 if h < 0 else (0xFFFF if h > 0xFFFF else h)
            o_conf[k, c] = cnt4[10, c]
            o_sat[k, c] = sat[c]
            vo = (cnt4[11, c] * vrel_gain) >> 16
            o_vrel[k, c] = vo if vo < 0xFFFF else 0xFFFF
        k += 1
        phase = 0
    return k, -1


# --------------------------------------------------------------------------- driver
_EST_SYNC4 = ((1, "stop_ticks"), (2, "stop_frac_q15"), (3, "health_uq15"), (4, "h_ema_uq15"),
              (5, "hw_ema_uq15"), (6, "spread_uq15"), (7, "n_est"), (8, "ms_est_kg"),
              (9, "ms_gate_kg"), (10, "conf_halfpct"), (11, "vrel_rms_q8v"),
              (16, "rh_acc_s32"), (17, "rh_n_u16"), (18, "rh_held_s16"),
              (19, "ride_trusted"))


class BatchEcu:
    """One ECU, as `EcuCore(calibration, dtc_snapshot)`, stepped a block of ticks at a time
    (successive `run` calls continue seamlessly). `python_solve=True` runs every window-end
    solve through the streaming `DamperEstimator._solve` (the kernel's fallback path).

    Raises ValueError if the calibration breaks a 64-bit bound the kernel relies on."""

    def __init__(self, calibration: Calibration,
                 dtc_snapshot: tuple[int, ...] | None = None,
                 python_solve: bool = False) -> None:
        cal = calibration
        # the reference objects: initial state, the window-end solve, operation cycles
        core = EcuCore(cal, dtc_snapshot=dtc_snapshot)
        self.core = core
        est = core.estimator
        self.cal = cal
        co = np.array(cal.lp_stage_q31, dtype=np.int64)
        shift = 31 - cal.lp_post_shift
        if int(np.abs(co).sum()) * (1 << 31) + (1 << shift) >= 1 << 63:
            raise ValueError("batch ECU: biquad accumulator bound exceeds int64")
        if cal.reg_limit ** 2 * cal.solve_period_ticks * (1 << cal.forget_shift) * 2 >= 1 << 62:
            raise ValueError("batch ECU: normal-equation sums could exceed int64")
        if (1 << (cal.in_shift + 17)) << cal.vel_shift_final >= 1 << 60:
            raise ValueError("batch ECU: velocity mean tracker could exceed int64")
        if len(cal.rem_v_q8v) != len(cal.rem_comp_q8v) or N_REGRESSORS != 10:
            raise ValueError("batch ECU: unsupported calibration layout")
        self.co = co
        self.cs = np.array([cal.forget_shift, cal.ridge_q30, cal.solve_period_ticks,
                            est._period_recip_q23, est._conf_data_q30, est._conf_spread_q30,
                            cal.h_ema_shift, cal.conf_ticks_full, *cal.health_gain_q16,
                            *cal.ms_gain_q16, *cal.ms_floor_kg, *cal.ms_worn_ref_kg,
                            cal.bush_b0_q30, cal.bush_b1_q30, cal.bush_na1_q30,
                            *cal.ms_worn_ref_stiff_kg, cal.rh_min_samples,
                            cal.rh_ema_shift, cal.rh_floor_q15, cal.rh_ref_q15,
                            cal.rh_vs_est_min_q15, cal.rh_lr_max_raw,
                            cal.rh_ref_share_q15, cal.rough_stop_frac_q15],
                           dtype=np.int64)
        self.flag = np.zeros(1, dtype=np.int64)
        self.python_solves = 0  # window ends that needed the streaming (Python) solve
        nrem = len(cal.rem_v_q8v)
        pp = core.plausibility.params
        if pp != PlausibilityParams():
            raise ValueError("batch ECU: only the default plausibility parameters")
        self.ps = np.array([pp.lost_ticks, pp.e2e_window_ticks, pp.e2e_max_invalid,
                            pp.stuck_ticks, pp.sat_level_q4_11, pp.level_window_log2,
                            pp.level_tol_q4_11, pp.clip_min_q4_11,
                            pp.level_max_clipped_log2], dtype=np.int64)
        nj = len(cal.rh_jack_v_q8v)
        self.ci = np.array([
            cal.bp_shift, cal.in_shift, shift, cal.vel_shift_final, cal.vel_gear_ticks,
            cal.reg_shift_x, cal.reg_shift_d, cal.reg_shift_f, cal.reg_shift_a, cal.reg_limit,
            cal.fric_gain_q16, cal.solve_period_ticks, cal.warmup_ticks, cal.holdoff_ticks,
            cal.stop_holdoff_ticks, cal.load_gate_min_est, cal.stop_margin_q8x,
            cal.wheel_clip_raw, cal.body_clip_raw, cal.vrel_min_q8v, cal.vrel_rms_shift,
            cal.vrel_out_gain_q16, cal.worn_q15, cal.ok_q15, cal.conf_min_halfpct,
            cal.rough_ticks_hold, cal.rough_stop_frac_q15,
            1 if core.dtc.config.damper_requires_sensor_tests_complete else 0, nrem,
            1 if python_solve else 0, cal.flat_clip_min_raw, cal.rough_worn_stop_frac_q15,
            cal.worn_rough_q15, nj, cal.rh_jack_fade_raw, est._fade_recip_q16,
            cal.rh_hinge_near_raw, cal.rh_hinge_q8x_per_raw, *cal.cpl_d_gain_q16],
            dtype=np.int64)
        rem = np.zeros((19, max(nrem, 4, nj)), dtype=np.int64)
        rem[0, :nrem] = cal.rem_v_q8v
        rem[1, :nrem] = cal.rem_comp_q8v
        rem[2, :nrem] = cal.rem_reb_q8v
        rem[3, :nrem] = cal.rem_slope_comp_q16
        rem[4, :nrem] = cal.rem_slope_reb_q16
        rem[5, :4] = cal.ms_min_kg
        rem[6, :4] = cal.ms_max_kg
        rem[7, :4] = cal.ms_design_kg
        rem[8, :4] = cal.travel_per_kg_q8x
        rem[9, :4] = cal.stop_gate_travel_q8x
        rem[10, :4] = cal.ms_stiff_min_kg
        rem[11, :4] = cal.rh_kg_per_raw_q16
        rem[12, :4] = cal.rh_stop_kg_per_raw_q16
        rem[13, :4] = cal.rh_contact_raw
        rem[14, :4] = cal.rh_max_raw
        rem[15, :nj] = cal.rh_jack_v_q8v
        rem[16, :nj] = cal.rh_jack_force_cn
        rem[17, :nj] = cal.rh_jack_slope_q24
        rem[18, :4] = cal.rh_raw_per_cn_q16
        self.rem = rem
        kinds = core.dtc.config.kinds
        dcfg = np.zeros((N_DTC, 10), dtype=np.int64)
        for i, e in enumerate(DTC_TABLE):
            d = kinds[e.kind].debounce
            cy = kinds[e.kind].cycles
            dcfg[i] = (d.inc_step, d.dec_step, d.fail_threshold, d.pass_threshold,
                       int(d.jump_down), d.jump_down_value, int(d.jump_up), d.jump_up_value,
                       cy.confirm_cycles, int(cy.warning_indicator))
        self.dcfg = dcfg
        z = np.zeros
        i64 = np.int64
        self.sc = np.array([est.ticks, est.vshift], dtype=i64)
        self.sens = z((4, 8), i64)
        self.xs = z((9, 4), i64)
        self.xc = z((4, 6), i64)
        self.lpx = z((4, 4), i64)
        self.xh = z((4, 2), i64)
        self.prv = z((4, 2), i64)  # previous body, wheel input per corner
        self.vdc = z(4, i64)
        self.vhp = z(4, i64)
        self.vhat = z(4, i64)
        self.vms = z(4, i64)
        self.bpr = z((4, 8), i64)
        self.bpf = z((4, 8), i64)
        self.lpr = z((4, 4), i64)
        self.lpf = z((4, 4), i64)
        self.bush = z((4, 4), i64)
        self.bpy = z((4, 8), i64)  # rows 2-3: the hinge chains (5-word compacted in est)
        self.lpy = z((4, 4), i64)
        self.rr = z((2, N_TRI), i64)
        self.ry = z((2, N_REGRESSORS), i64)
        self.rsh = np.full((2, N_REGRESSORS + 1), NE_SHIFT_MIN, dtype=i64)  # s_i, then s_y
        self.cnt2 = np.array([est.n_acc, est.holdoff, est.valid_ticks], dtype=i64)
        self.cnt4 = z((20, 4), i64)
        for row, name in _EST_SYNC4:
            self.cnt4[row] = getattr(est, name)
        self.cnt4[12] = est.verdict
        self.cnt4[13] = est.state
        self.cnt4[14] = core._last_body
        self.cnt4[15] = core._last_wheel
        self.sat = np.array([s.count for s in est.sat], dtype=i64)
        self.chan = z((8, 5), i64)
        self.frm = z((4, 3), i64)
        mon = core.ride_monitor
        mp = mon.params
        self.rp = np.array([mp.hp_shift, mp.lp_shift, mp.window_log2, mp.warmup_ticks,
                            mp.fresh_max_age_ticks, mp.x_min_rms_raw, mp.rho_min_q8,
                            mp.power_lo_q8, mp.power_hi_q8, X_SHIFT, CHAIN_SHIFT,
                            G2_Q16], dtype=i64)
        self.rm = z((4, 20), i64)
        for c in range(N_CORNERS):
            self.rm[c, 0:7] = mon.x_s32[c]
            self.rm[c, 7:14] = mon.r_s32[c]
            self.rm[c, 14:20] = (mon.held_s16[c], mon.age_u8[c], mon.n_u16[c], mon.sxx_s64[c],
                                 mon.srr_s64[c], mon.sxr_s64[c])
        self.rmp = np.array(mon.verdict_u8, dtype=i64)
        self.rmg = np.array([mon.ticks_u16, mon.sat.count], dtype=i64)
        self.rrep = z(4, i64)
        self.rfr = z(4, np.bool_)
        self._dtc_from_manager(core.dtc)

    @classmethod
    def from_core(cls, core: EcuCore) -> BatchEcu:
        """A batch ECU in the state of `core`, which must not have stepped yet (its
        calibration and DTC memory are copied; `core` itself is left as it is)."""
        if not isinstance(core, EcuCore) or core.estimator.ticks != 0:
            raise ValueError("BatchEcu.from_core needs an EcuCore that has not stepped yet")
        if not all(core.fitted):
            raise ValueError("BatchEcu.from_core: the batch form runs four fitted corners "
                             "(variant coding: every corner fitted)")
        ecu = cls(core.cal)
        m = core.dtc
        if (m.config != ecu.core.dtc.config or core.plausibility.params != PlausibilityParams()
                or core.ride_monitor.params != RideMonitorParams()):
            raise ValueError("BatchEcu.from_core: only the default DTC, plausibility and "
                             "ride-monitor configuration")
        ecu._dtc_from_manager(m)
        return ecu

    def dtc_snapshot(self) -> tuple[int, ...]:
        """`EcuCore.dtc_snapshot` of the current state. The batch form captures no freeze
        frames (they serve the UDS tester, not the evaluation): its records stay empty."""
        self._dtc_to_manager()
        return self.core.dtc_snapshot()

    # -- shared streaming code on the batch state ----------------------------------------
    def _dtc_from_manager(self, m: DtcManager) -> None:
        self.ign = m.ignition_on
        self.status = np.array(m.status_u8, dtype=np.int64)
        self.deb = np.array(m.debounce_s16, dtype=np.int64)
        self.failed = np.array(m.failed_cycles_u8, dtype=np.int64)
        self.healing = np.array(m.healing_cycles_u8, dtype=np.int64)
        self.aging = np.array(m.aging_cycles_u8, dtype=np.int64)

    def start_operation_cycle(self) -> None:
        """`EcuCore.start_operation_cycle`, by the streaming DtcManager on this state."""
        self._dtc_to_manager()
        self.core.start_operation_cycle()
        self._dtc_from_manager(self.core.dtc)

    def _dtc_to_manager(self) -> None:
        m = self.core.dtc
        m.status_u8 = [int(v) for v in self.status]
        m.debounce_s16 = [int(v) for v in self.deb]
        m.failed_cycles_u8 = [int(v) for v in self.failed]
        m.healing_cycles_u8 = [int(v) for v in self.healing]
        m.aging_cycles_u8 = [int(v) for v in self.aging]
        m.ignition_on = bool(self.ign)

    def _solve(self, ax: int) -> None:
        """`DamperEstimator._solve` (the streaming code) on this state."""
        est: DamperEstimator = self.core.estimator
        est.rr_s32[ax] = [int(v) for v in self.rr[ax]]
        est.ry_s32[ax] = [int(v) for v in self.ry[ax]]
        est.rs_u8[ax] = [int(v) for v in self.rsh[ax, :N_REGRESSORS]]
        est.ys_u8[ax] = int(self.rsh[ax, N_REGRESSORS])
        est.n_acc = [int(v) for v in self.cnt2[0]]
        est.valid_ticks = [int(v) for v in self.cnt2[2]]
        est.vms = [int(v) for v in self.vms]
        for row, name in _EST_SYNC4:
            setattr(est, name, [int(v) for v in self.cnt4[row]])
        for c in range(N_CORNERS):
            est.sat[c].count_u16 = int(self.sat[c])
        est._solve(ax)
        self.rr[ax] = est.rr_s32[ax]
        self.ry[ax] = est.ry_s32[ax]
        self.rsh[ax, :N_REGRESSORS] = est.rs_u8[ax]
        self.rsh[ax, N_REGRESSORS] = est.ys_u8[ax]
        self.cnt2[0] = est.n_acc
        for row, name in _EST_SYNC4:
            self.cnt4[row] = getattr(est, name)
        self.sat[:] = [s.count for s in est.sat]

    # -- stepping ------------------------------------------------------------------------
    def run(self, body_q4_11: np.ndarray, wheel_q4_11: np.ndarray,
            sample_ok: np.ndarray | None = None,
            cycle_start_after: tuple[int, ...] = (),
            ride_height_s12: np.ndarray | None = None,
            ride_fresh: np.ndarray | None = None) -> BatchOutput:
        """Step T ticks: `body_q4_11`, `wheel_q4_11` (T, 4) int16 counts, `sample_ok` (T, 4)
        bool (default all True). `cycle_start_after`: ticks (block-relative) after whose
        step an operation cycle starts (as `EcuCore.start_operation_cycle`).
        `ride_height_s12` (T, 4) RIDE_HEIGHT raw values, used where `ride_fresh` (T, 4)
        bool is True (both None: no ride-height input)."""
        body, wheel, ok, ride, fresh = check_inputs(body_q4_11, wheel_q4_11, sample_ok,
                                                    ride_height_s12, ride_fresh)
        n = body.shape[0]
        z4 = [np.zeros((n, 4), dtype=np.int64) for _ in range(5)]
        out = BatchOutput(z4[0], z4[1], z4[2], z4[3], z4[4],
                          np.zeros((n, N_DTC), dtype=np.int64), np.zeros(n, dtype=np.bool_))
        k = 0
        for stop in sorted({int(t) + 1 for t in cycle_start_after if 0 <= t < n}) + [n]:
            phase = 0
            while True:
                k, ax = self._call(k, phase, stop, body, wheel, ok, ride, fresh, out)
                if ax < 0:
                    break
                self._solve(ax)
                self.python_solves += 1
                phase = ax + 1
            if stop - 1 in cycle_start_after:
                self.start_operation_cycle()
        return out

    def _call(self, k: int, phase: int, stop: int, body: np.ndarray, wheel: np.ndarray,
              ok: np.ndarray, ride: np.ndarray, fresh: np.ndarray,
              o: BatchOutput) -> tuple[int, int]:
        if not self.ign:
            raise ValueError("batch ECU: ignition off is not supported")
        return _kernel(k, phase, stop, body, wheel, ok, ride, fresh, self.ci, self.rem,
                       self.co, self.sc, self.ps, self.sens, self.xs, self.cs, self.flag,
                       self.rp, self.rm, self.rmp, self.rmg, self.rrep, self.rfr,
                       self.xc, self.lpx,
                       self.xh, self.prv, self.vdc, self.vhp, self.vhat, self.vms, self.bpr,
                       self.bpf, self.lpr, self.lpf, self.bush,
                       self.bpy, self.lpy, self.rr, self.ry, self.rsh, self.cnt2, self.cnt4,
                       self.sat,
                       self.status, self.deb, self.failed, self.healing, self.aging,
                       self.dcfg, self.chan, self.frm, o.state, o.health_q15,
                       o.confidence_halfpct, o.saturation_count, o.vrel_rms_q6_mmps,
                       o.dtc_status, o.amber_lamp)


def check_inputs(body_q4_11: np.ndarray, wheel_q4_11: np.ndarray,
                 sample_ok: np.ndarray | None, ride_height_s12: np.ndarray | None,
                 ride_fresh: np.ndarray | None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A batch form's inputs checked, each error naming the argument: (body, wheel, ride)
    as (T, 4) int64 counts, (ok, fresh) as (T, 4) bool; `sample_ok` None is all True, both
    ride arguments None no ride-height input (zeros, never fresh)."""
    body = _counts(body_q4_11, "body_q4_11")
    wheel = _counts(wheel_q4_11, "wheel_q4_11")
    n = body.shape[0]
    if wheel.shape[0] != n:
        raise ValueError(f"wheel_q4_11 has {wheel.shape[0]} ticks, body_q4_11 {n}")
    if sample_ok is None:
        ok = np.ones((n, 4), dtype=np.bool_)
    else:
        ok = np.asarray(sample_ok)
        if ok.shape != (n, 4) or ok.dtype != np.bool_:
            raise ValueError(f"sample_ok must be a ({n}, 4) bool array, got {ok.shape} "
                             f"{ok.dtype}")
    if (ride_height_s12 is None) != (ride_fresh is None):
        raise ValueError("ride_height_s12 and ride_fresh go together")
    if ride_height_s12 is None or ride_fresh is None:
        ride = np.zeros((n, 4), dtype=np.int64)
        fresh = np.zeros((n, 4), dtype=np.bool_)
    else:
        ride = _counts(ride_height_s12, "ride_height_s12")
        fresh = np.asarray(ride_fresh)
        if ride.shape[0] != n or fresh.shape != (n, 4) or fresh.dtype != np.bool_:
            raise ValueError(f"ride_height_s12 and ride_fresh must be ({n}, 4) (int, "
                             f"bool), got {ride.shape}, {fresh.shape} {fresh.dtype}")
        if ride.size and (ride.min() < -2048 or ride.max() > 2047):
            raise ValueError("ride_height_s12 must hold 12-bit signed values")
    return body, wheel, ok, ride, fresh


def _counts(a: np.ndarray, name: str) -> np.ndarray:
    arr = np.asarray(a)
    if arr.ndim != 2 or arr.shape[1] != 4:
        raise ValueError(f"{name} must be a (T, 4) array, got shape {arr.shape}")
    if arr.dtype.kind not in "iu" or (arr.size and (arr.min() < -32768 or arr.max() > 32767)):
        raise ValueError(f"{name} must hold int16 counts")
    return np.ascontiguousarray(arr, dtype=np.int64)


def run_batch(calibration: Calibration, body_q4_11: np.ndarray, wheel_q4_11: np.ndarray,
              sample_ok: np.ndarray | None = None,
              cycle_start_after: tuple[int, ...] = (0,)) -> list[BatchOutput]:
    """R runs at once: `body_q4_11`, `wheel_q4_11` (R, T, 4), `sample_ok` (R, T, 4) or None.
    Each run is a fresh ECU; by default an operation cycle starts after tick 0 (as the
    first OPERATION_CYCLE frame does in `tools.evaluation.ecurun.run_ecu`)."""
    b = np.asarray(body_q4_11)
    w = np.asarray(wheel_q4_11)
    if b.ndim != 3 or b.shape != w.shape:
        raise ValueError(f"body and wheel counts must be (R, T, 4) alike, got {b.shape}, "
                         f"{w.shape}")
    outs = []
    for r in range(b.shape[0]):
        okr = None if sample_ok is None else np.asarray(sample_ok)[r]
        outs.append(BatchEcu(calibration).run(b[r], w[r], okr, cycle_start_after))
    return outs
