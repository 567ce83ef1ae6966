"""Vehicle speed over time: piecewise-linear speed profiles with exact distance.

A profile is a list of knots (t, v) with speed linear between knots (constant acceleration)
and held after the last knot, optionally repeated with a period. Distance is the exact
integral (piecewise quadratic), so position on the road never drifts with step size.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

KPH_PER_MPS = 3.6
MAX_SPEED_KPH = 400.0
DEFAULT_STOPGO_ACCEL_MPS2 = 1.5
"""Acceleration and braking of "stopgo:" profiles when the text gives none (calm driving)."""


def _check_kph(kph: float, what: str) -> float:
    try:
        value = float(kph)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{what} must be a number in km/h, got {kph!r}") from err
    if not (math.isfinite(value) and 0.0 <= value <= MAX_SPEED_KPH):
        raise ValueError(f"{what} must be between 0 and {MAX_SPEED_KPH:g} km/h, got {kph!r}")
    return value


def _fmt(value: float) -> str:
    return f"{value:g}"


@dataclass(frozen=True)
class SpeedProfile:
    """Speed linear between knots (knot_t_s strictly increasing from 0, knot_v_mps >= 0),
    held after the last knot; with period_s set, the knots describe one cycle
    (knot_t_s[-1] == period_s, same speed at both ends) that repeats forever.

    label is the parse_speed_profile text that rebuilds the profile ("" if none).
    """

    knot_t_s: tuple[float, ...]
    knot_v_mps: tuple[float, ...]
    period_s: float | None = None
    label: str = ""
    _t: np.ndarray = field(init=False, repr=False, compare=False)
    _v: np.ndarray = field(init=False, repr=False, compare=False)
    _d: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        t = np.array(self.knot_t_s, dtype=np.float64)
        v = np.array(self.knot_v_mps, dtype=np.float64)
        if t.ndim != 1 or t.size < 1 or v.shape != t.shape:
            raise ValueError("speed profile needs equal, non-empty knot_t_s and knot_v_mps")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
            raise ValueError("speed profile knots must be finite")
        if t[0] != 0.0 or np.any(np.diff(t) <= 0):
            raise ValueError("speed profile knot_t_s must start at 0 and strictly increase")
        if np.any(v < 0):
            raise ValueError(f"speed profile speeds must be >= 0 m/s, got min {v.min():g}")
        if self.period_s is not None:
            if not (math.isfinite(self.period_s) and self.period_s > 0):
                raise ValueError(f"speed profile period_s must be positive, got {self.period_s}")
            if t[-1] != self.period_s or v[0] != v[-1]:
                raise ValueError(
                    "periodic speed profile must end its knots at period_s with the start speed"
                )
        d = np.concatenate(([0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))))
        object.__setattr__(self, "knot_t_s", tuple(float(x) for x in t))
        object.__setattr__(self, "knot_v_mps", tuple(float(x) for x in v))
        object.__setattr__(self, "_t", t)
        object.__setattr__(self, "_v", v)
        object.__setattr__(self, "_d", d)

    def _local(self, t_s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """(cycle count, time within cycle) for each t; validates t >= 0."""
        t = np.asarray(t_s, dtype=np.float64)
        if t.size and not (np.all(np.isfinite(t)) and np.min(t) >= 0):
            raise ValueError("speed profile time t_s must be finite and >= 0")
        if self.period_s is None:
            return np.zeros_like(t), t
        cycles = np.floor(t / self.period_s)
        tau = np.clip(t - cycles * self.period_s, 0.0, self.period_s)
        return cycles, tau

    def speed_mps(self, t_s: np.ndarray | float) -> np.ndarray:
        """Speed at times t_s, m/s."""
        _, tau = self._local(t_s)
        return np.interp(tau, self._t, self._v)

    def speed_kph(self, t_s: np.ndarray | float) -> np.ndarray:
        """Speed at times t_s, km/h."""
        return self.speed_mps(t_s) * KPH_PER_MPS

    def distance_m(self, t_s: np.ndarray | float) -> np.ndarray:
        """Distance travelled since t = 0, m: the exact integral of speed_mps."""
        cycles, tau = self._local(t_s)
        t, v, d = self._t, self._v, self._d
        i = np.clip(np.searchsorted(t, tau, side="right") - 1, 0, t.size - 1)
        dt = tau - t[i]
        # Acceleration of the segment starting at knot i; zero after the last knot (hold).
        accel = np.zeros_like(t)
        accel[:-1] = np.diff(v) / np.diff(t)
        dist = d[i] + v[i] * dt + 0.5 * accel[i] * dt * dt
        if self.period_s is not None:
            dist = dist + cycles * d[-1]
        return dist


def constant(kph: float) -> SpeedProfile:
    """Constant speed kph km/h."""
    v = _check_kph(kph, "constant speed")
    return SpeedProfile((0.0,), (v / KPH_PER_MPS,), label=_fmt(v))


def ramp(kph_from: float, kph_to: float, duration_s: float) -> SpeedProfile:
    """Linear speed change from kph_from to kph_to over duration_s, then hold kph_to."""
    v0 = _check_kph(kph_from, "ramp start speed")
    v1 = _check_kph(kph_to, "ramp end speed")
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"ramp duration_s must be positive, got {duration_s!r}")
    return SpeedProfile(
        (0.0, float(duration_s)),
        (v0 / KPH_PER_MPS, v1 / KPH_PER_MPS),
        label=f"ramp:{_fmt(v0)}:{_fmt(v1)}:{_fmt(duration_s)}",
    )


def stop_and_go(
    cruise_kph: float, period_s: float, stop_s: float, accel_mps2: float
) -> SpeedProfile:
    """Repeating stop-and-go cycles of period_s: standstill for stop_s, accelerate at
    accel_mps2 to cruise_kph, cruise, brake at accel_mps2 to a stop. Starts at standstill."""
    v = _check_kph(cruise_kph, "stop-and-go cruise speed") / KPH_PER_MPS
    if v <= 0:
        raise ValueError("stop-and-go cruise speed must be above 0 km/h")
    if not (math.isfinite(accel_mps2) and 0 < accel_mps2 <= 10.0):
        raise ValueError(f"stop-and-go accel_mps2 must be in (0, 10] m/s^2, got {accel_mps2!r}")
    if not (math.isfinite(stop_s) and stop_s > 0):
        raise ValueError(f"stop-and-go stop_s must be positive, got {stop_s!r}")
    if not (math.isfinite(period_s) and period_s > 0):
        raise ValueError(f"stop-and-go period_s must be positive, got {period_s!r}")
    t_accel = v / accel_mps2
    cruise_s = period_s - stop_s - 2.0 * t_accel
    if cruise_s < 0:
        raise ValueError(
            f"stop-and-go period_s={period_s} s is too short: standstill {stop_s} s plus "
            f"accelerating and braking 2 x {t_accel:.2f} s at {accel_mps2} m/s^2 need "
            f"{stop_s + 2 * t_accel:.2f} s"
        )
    t = [0.0, stop_s, stop_s + t_accel]
    vs = [0.0, 0.0, v]
    if cruise_s > 0:
        t.append(stop_s + t_accel + cruise_s)
        vs.append(v)
    t.append(float(period_s))
    vs.append(0.0)
    label = (
        f"stopgo:{_fmt(cruise_kph)}:{_fmt(period_s)}:{_fmt(stop_s)}:{_fmt(accel_mps2)}"
    )
    return SpeedProfile(tuple(t), tuple(vs), period_s=float(period_s), label=label)


_SYNTAX = "expected '80', 'const:80', 'ramp:30:130:300' or 'stopgo:40:60:10[:1.5]'"


def parse_speed_profile(text: str) -> SpeedProfile:
    """Build a profile from text (speeds km/h, times s, acceleration m/s^2):

    - ``"80"`` or ``"const:80"``: constant 80 km/h;
    - ``"ramp:30:130:300"``: 30 to 130 km/h linearly over 300 s, then hold 130 km/h;
    - ``"stopgo:40:60:10"`` or ``"stopgo:40:60:10:2"``: cycles of 60 s, 10 s standstill,
      accelerate and brake at 1.5 m/s^2 (or the optional fifth field) around 40 km/h cruise.

    Raises ValueError naming the text for anything else.
    """
    if not isinstance(text, str) or not text.strip():
        raise ValueError(f"empty speed profile {text!r}; {_SYNTAX}")
    parts = [p.strip() for p in text.strip().lower().split(":")]
    kind, args = (parts[0], parts[1:]) if not _is_number(parts[0]) else ("const", parts)
    try:
        values = [float(a) for a in args]
    except ValueError as err:
        raise ValueError(f"bad speed profile {text!r}: fields must be numbers; {_SYNTAX}") from err
    try:
        if kind in ("const", "constant") and len(values) == 1:
            return constant(values[0])
        if kind == "ramp" and len(values) == 3:
            return ramp(*values)
        if kind in ("stopgo", "stop_and_go") and len(values) in (3, 4):
            accel = values[3] if len(values) == 4 else DEFAULT_STOPGO_ACCEL_MPS2
            return stop_and_go(values[0], values[1], values[2], accel)
    except ValueError as err:
        raise ValueError(f"bad speed profile {text!r}: {err}") from err
    raise ValueError(f"bad speed profile {text!r}; {_SYNTAX}")


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
