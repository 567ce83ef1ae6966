"""Ride-height plausibility: does each RIDE_HEIGHT signal move with the suspension travel
that the corner's two accelerometers show?

Per corner the relative acceleration ``a = wheel - body`` (counts) runs through two
first-order high-passes and two leaky integrators, ``X = LP1^2 HP1 HP1 I I a``, and the
held ride value through four high-passes, ``R = LP1^2 HP1^4 r``: the same pole
``1 - 2**-hp_shift`` everywhere (1 Hz at 200 Hz and shift 5) and the same two first-order
low-passes (``2**-lp_shift``: 4 Hz at shift 3, which takes the ride sensor's lag and its
frame hold out of the comparison). Both are then ``s^4 / (s + w)^4`` of the travel, so a
sound sensor gives ``X = x_per_raw * R`` (the accelerometers' counts per g, the sample
period and the DBC's 0.05 mm: `X_PER_RAW_Q8`), whatever the corner's load, bias or ride
offset. The 1 Hz corner keeps the accelerometers' low-frequency errors (noise integrated
twice, tilt while braking) small against the travel. Both chains run on their inputs
scaled up by ``CHAIN_SHIFT``, so no stage's rounding leaves a dead-band offset.

Over a window of ``2**window_log2`` usable ticks (the corner's sample valid, a ride value
fresh within ``fresh_max_age_ticks``, the estimator's gate open: the suspension moves, no
clip within its rough hold) the monitor sums ``Xs^2``, ``R^2`` and ``Xs R`` (``Xs`` is
about 0.82 times the travel in ride-raw counts: ``x_per_raw / 2**X_SHIFT``) and judges:

- NOT_COMPLETE where the travel hardly moves (``Xs`` rms below ``x_min_rms_raw``);
- PREPASSED where ``Xs`` and ``R`` correlate by at least ``rho_min_q8 / 256`` and the
  ride signal's power lies within ``power_lo_q8 .. power_hi_q8`` (/256) of the travel's;
- else PREFAILED: a stuck, inverted, disconnected, noisy or wrongly scaled sensor.

A constant offset of a sensor (its zero point) moves neither ``R`` nor the correlation, so
this monitor cannot see it (docs/estimator.md, "Ride-height plausibility (session 20)").

`verdict_u8` holds each corner's latest judged window: UNTESTED, PASSED or FAILED. The
pipeline lets the estimator average a corner's ride values unless its latest window
failed, and lets it use them (ride load, stop position, hinge) only once one passed; a
failed window makes it forget them. Integer-only: adds, shifts and three multiplies per
corner and tick (the sums, int64); at a window's end a few more to judge it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from ecu.core.dtc import N_CORNERS, Report
from ecu.core.fixmath import Q31_MAX, Q31_MIN, U16_MAX, SatCounter, hp1_cascade, sat_q31

UNTESTED, PASSED, FAILED = 0, 1, 2  # verdict_u8: the latest judged window of a corner

_NC = int(Report.NOT_COMPLETE)
_PP = int(Report.PREPASSED)
_PF = int(Report.PREFAILED)

X_SHIFT = 9
"""``Xs = X >> (X_SHIFT + CHAIN_SHIFT)``: the accelerometers' travel near ride-raw units."""
X_PER_RAW_Q8 = 106925
"""``X`` per ride raw count, Q8: 2048 counts/g * (200 Hz)^2 * 0.05 mm / 9.80665 m/s^2
= 417.676 (a double sum of counts per tick is counts * s^2 * fs^2)."""
CHAIN_SHIFT = 8
"""Both chains run on their input ``<< CHAIN_SHIFT``, so the rounding dead band of each
stage (up to half its pole's ``2**shift``) is a small fraction of a count, not a bias that
the integrators would pile up."""
G2_Q16 = (X_PER_RAW_Q8 * X_PER_RAW_Q8) >> (2 * X_SHIFT)
"""``(x_per_raw / 2**X_SHIFT)^2``, Q16: the ride power that matches the travel's."""
_SUM_BITS = 23  # the three sums are shifted below 2**23 before they are multiplied


@dataclass(frozen=True)
class RideMonitorParams:
    """Thresholds of the ride-height plausibility monitor (see the module docstring)."""

    hp_shift: int = 5
    lp_shift: int = 3
    window_log2: int = 10
    warmup_ticks: int = 1000
    fresh_max_age_ticks: int = 8
    x_min_rms_raw: int = 2
    rho_min_q8: int = 179
    power_lo_q8: int = 102
    power_hi_q8: int = 640

    def __post_init__(self) -> None:
        if not 4 <= self.hp_shift <= 12:
            raise ValueError(f"ride monitor hp_shift must be 4..12, got {self.hp_shift}")
        if not 1 <= self.lp_shift <= 8:
            raise ValueError(f"ride monitor lp_shift must be 1..8, got {self.lp_shift}")
        if not 6 <= self.window_log2 <= 15:
            raise ValueError(f"ride monitor window_log2 must be 6..15, got {self.window_log2}")
        if not 0 <= self.warmup_ticks <= U16_MAX:
            raise ValueError(f"ride monitor warmup_ticks must be 0..65535, got {self.warmup_ticks}")
        if not 1 <= self.fresh_max_age_ticks <= 255:
            raise ValueError("ride monitor fresh_max_age_ticks must be 1..255, got "
                             f"{self.fresh_max_age_ticks}")
        if not 1 <= self.x_min_rms_raw <= 2047:
            raise ValueError("ride monitor x_min_rms_raw must be 1..2047, got "
                             f"{self.x_min_rms_raw}")
        if not 1 <= self.rho_min_q8 <= 256:
            raise ValueError(f"ride monitor rho_min_q8 must be 1..256, got {self.rho_min_q8}")
        if not 1 <= self.power_lo_q8 < 256 < self.power_hi_q8 <= 65535:
            raise ValueError("ride monitor needs 1 <= power_lo_q8 < 256 < power_hi_q8 <= 65535, "
                             f"got {self.power_lo_q8}, {self.power_hi_q8}")


def _lp(st: list[int], i: int, x: int, m: int, mhalf: int) -> int:
    """First-order low-pass y += (x - y) 2**-m; state st[i] = y."""
    y = st[i] + ((x - st[i] + mhalf) >> m)
    st[i] = y
    return y


class RideMonitor:
    """All corners; `step` once per tick, before the estimator."""

    __slots__ = ("params", "sat", "x_s32", "r_s32", "held_s16", "age_u8", "ticks_u16", "n_u16",
                 "sxx_s64", "srr_s64", "sxr_s64", "verdict_u8")

    def __init__(self, params: RideMonitorParams | None = None) -> None:
        self.params = params if params is not None else RideMonitorParams()
        self.sat = SatCounter()
        # X chain: a[-1] y1 y2 (high-passes), i1 i2 (integrators), lp1 lp2;
        # R chain: r[-1] y1 y2 y3 y4 (high-passes), lp1 lp2
        self.x_s32 = [[0] * 7 for _ in range(N_CORNERS)]
        self.r_s32 = [[0] * 7 for _ in range(N_CORNERS)]
        self.held_s16 = [0] * N_CORNERS  # the last fresh ride value (raw)
        self.age_u8 = [255] * N_CORNERS  # ticks since it came (255: none yet, or long ago)
        self.ticks_u16 = 0
        self.n_u16 = [0] * N_CORNERS  # ticks summed in the current window
        self.sxx_s64 = [0] * N_CORNERS
        self.srr_s64 = [0] * N_CORNERS
        self.sxr_s64 = [0] * N_CORNERS
        self.verdict_u8 = [UNTESTED] * N_CORNERS  # the latest judged window

    def step(self, body_q4_11: Sequence[int], wheel_q4_11: Sequence[int],
             ok: Sequence[bool], ride_s12: Sequence[int], ride_fresh: Sequence[bool],
             usable: Sequence[bool]) -> tuple[int, int, int, int]:
        """One tick (held samples, as the estimator gets them; a ride value counts only where
        it is fresh, and is held). `usable`: the tick may be summed (the estimator's gate: the
        suspension moves, no clip within its rough hold).
        Returns a Report per corner (a verdict at window ends)."""
        p = self.params
        k = p.hp_shift
        half = 1 << (k - 1)
        m = p.lp_shift
        mhalf = 1 << (m - 1)
        if self.ticks_u16 < p.warmup_ticks:
            self.ticks_u16 += 1
        warm = self.ticks_u16 >= p.warmup_ticks
        out = [_NC, _NC, _NC, _NC]
        for c in range(N_CORNERS):
            if ride_fresh[c]:
                self.held_s16[c] = ride_s12[c]
                self.age_u8[c] = 0
            elif self.age_u8[c] < 255:
                self.age_u8[c] += 1
            st = self.x_s32[c]
            y2 = hp1_cascade(st, 2, (wheel_q4_11[c] - body_q4_11[c]) << CHAIN_SHIFT, k, half,
                             self.sat)
            i1 = st[3] - ((st[3] + half) >> k) + y2
            i2 = st[4] - ((st[4] + half) >> k) + i1
            if not (Q31_MIN <= i1 <= Q31_MAX and Q31_MIN <= i2 <= Q31_MAX):
                i1, i2 = sat_q31(i1, self.sat), sat_q31(i2, self.sat)
            st[3] = i1
            st[4] = i2
            x = _lp(st, 6, _lp(st, 5, i2, m, mhalf), m, mhalf)
            rs = self.r_s32[c]
            r = hp1_cascade(rs, 4, self.held_s16[c] << CHAIN_SHIFT, k, half, self.sat)
            r = _lp(rs, 6, _lp(rs, 5, r, m, mhalf), m, mhalf) >> CHAIN_SHIFT
            if not (warm and ok[c] and usable[c] and self.age_u8[c] <= p.fresh_max_age_ticks):
                continue
            xs = x >> (X_SHIFT + CHAIN_SHIFT)
            self.sxx_s64[c] += xs * xs
            self.srr_s64[c] += r * r
            self.sxr_s64[c] += xs * r
            self.n_u16[c] += 1
            if self.n_u16[c] >= 1 << p.window_log2:
                out[c] = self._judge(c)
        return out[0], out[1], out[2], out[3]

    def _judge(self, c: int) -> int:
        p = self.params
        sxx, srr, sxr = self.sxx_s64[c], self.srr_s64[c], self.sxr_s64[c]
        self.n_u16[c] = 0
        self.sxx_s64[c] = self.srr_s64[c] = self.sxr_s64[c] = 0
        if sxx >> p.window_log2 < p.x_min_rms_raw * p.x_min_rms_raw:
            return _NC  # the suspension hardly moved: nothing to compare
        top = sxx if sxx > srr else srr
        while top >= 1 << _SUM_BITS:  # normalise: products of two sums stay below 2**62
            top >>= 1
            sxx >>= 1
            srr >>= 1
            sxr >>= 1  # arithmetic: rounds towards -inf, |sxr| <= sqrt(sxx srr) still
        # power: srr (x_per_raw / 2**X_SHIFT)^2 within [lo, hi] / 256 of sxx
        pr = srr * G2_Q16  # < 2**23 * 2**16
        good = (sxr > 0 and (sxr * sxr) << 16 >= p.rho_min_q8 * p.rho_min_q8 * sxx * srr
                and pr << 8 >= p.power_lo_q8 * (sxx << 16)
                and pr << 8 <= p.power_hi_q8 * (sxx << 16))
        self.verdict_u8[c] = PASSED if good else FAILED
        return _PP if good else _PF
