"""Cost of the damper-health estimator: measured operation counts per corner and sample,
state and constant bytes, and streaming speed of the whole EcuCore (4 corners, CPython).

Operation counts are measured, not estimated: the estimator is stepped with inputs wrapped
in a counting int (every multiply, add/subtract, shift, compare and division on data that
derives from the samples is counted; loop indices and tick counters are plain ints and are
not). Divider calls (`fixmath.udiv_frac`, shift-subtract) are counted separately.

Run: python benchmarks/bench_ecu.py [--seconds 60]
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from typing import Any

import numpy as np

import ecu.core.fixmath as fixmath
import ecu.core.linsolve as linsolve
from ecu.calibration_io import load_calibration
from ecu.core.debug import width_of
from ecu.core.estimator import DamperEstimator
from ecu.core.pipeline import CoreInput, EcuCore
from ecu.core.plausibility import PlausibilityBank
from ecu.core.ride_monitor import RideMonitor
from plant.scenario import Scenario
from plant.sim import run
from tools.evaluation.ecurun import ride_inputs

OPS: Counter[str] = Counter()


class CountingInt(int):
    """An int that counts the arithmetic done on it (results stay counting)."""

    def _op(kind: str, f: Any) -> Any:  # type: ignore[misc]  # noqa: N805
        def g(a: int, b: int) -> CountingInt:
            OPS[kind] += 1
            return CountingInt(f(int(a), int(b)))
        return g

    __mul__ = __rmul__ = _op("mul", lambda a, b: a * b)
    __add__ = __radd__ = _op("add", lambda a, b: a + b)
    __sub__ = _op("add", lambda a, b: a - b)
    __rsub__ = _op("add", lambda a, b: b - a)
    __rshift__ = _op("shift", lambda a, b: a >> b)
    __rrshift__ = _op("shift", lambda a, b: b >> a)
    __lshift__ = _op("shift", lambda a, b: a << b)
    __rlshift__ = _op("shift", lambda a, b: b << a)
    __and__ = __rand__ = _op("logic", lambda a, b: a & b)
    __or__ = __ror__ = _op("logic", lambda a, b: a | b)
    __floordiv__ = _op("div", lambda a, b: a // b)
    __truediv__ = _op("div", lambda a, b: a // b)
    __mod__ = _op("div", lambda a, b: a % b)

    def _cmp(f: Any) -> Any:  # type: ignore[misc]  # noqa: N805
        def g(a: int, b: int) -> bool:
            OPS["compare"] += 1
            return bool(f(int(a), int(b)))
        return g

    __lt__ = _cmp(lambda a, b: a < b)
    __le__ = _cmp(lambda a, b: a <= b)
    __gt__ = _cmp(lambda a, b: a > b)
    __ge__ = _cmp(lambda a, b: a >= b)

    def __neg__(self) -> CountingInt:
        OPS["add"] += 1
        return CountingInt(-int(self))

    def __abs__(self) -> CountingInt:
        OPS["compare"] += 1
        return CountingInt(abs(int(self)))

    __hash__ = int.__hash__


def _count_dividers() -> None:
    orig = fixmath.udiv_frac

    def counted(n: int, d: int, f: int) -> int:
        OPS["udiv_frac"] += 1
        return orig(n, d, f)
    fixmath.udiv_frac = counted  # type: ignore[assignment]
    linsolve.udiv_frac = counted  # type: ignore[assignment]


# Declared word of each state attribute (bytes per element); axle-level state is shared by
# the axle's two corners. Checked against the values seen in the run.
STATE_WORDS: dict[str, int] = {
    "xc": 4, "xh": 4, "prev_body_q4_11": 2, "prev_wheel_q4_11": 2,
    "vdc": 8, "vhp_prev": 4, "vhat_q8v": 4, "vms": 8, "bp_r": 4,
    "bp_f": 4, "bush_s32": 4, "bp_y": 4, "rr_s32": 4, "ry_s32": 4, "rs_u8": 1,
    "ys_u8": 1, "n_acc": 2, "holdoff": 2,
    "valid_ticks": 4,
    "rough_hold": 2, "stop_ticks": 2, "stop_frac_q15": 2, "health_uq15": 2, "h_ema_uq15": 2,
    "hw_ema_uq15": 2, "spread_uq15": 2, "n_est": 2, "ms_est_kg": 2, "ms_gate_kg": 2,
    "rh_acc_s32": 4, "rh_n_u16": 2, "rh_held_s16": 2, "bp_h": 4, "ride_trusted": 1,
    "conf_halfpct": 1, "vrel_rms_q8v": 4, "verdict": 1, "state": 1, "ticks": 4, "vshift": 1,
}
UNSIGNED = {"ride_trusted", "rs_u8", "ys_u8",
            "health_uq15", "h_ema_uq15", "hw_ema_uq15", "spread_uq15", "rh_n_u16",
            "conf_halfpct", "verdict", "state", "ticks", "vshift", "n_acc",
            "holdoff", "valid_ticks", "rough_hold", "stop_ticks", "n_est", "ms_est_kg",
            "ms_gate_kg", "vrel_rms_q8v"}
BIQUADS = ("lp_x", "lp_r", "lp_f", "lp_y", "lp_h")


def _flatten(v: Any) -> list[int]:
    if isinstance(v, int):
        return [int(v)]
    if isinstance(v, list):
        return [x for e in v for x in _flatten(e)]
    return []


def state_bytes(est: DamperEstimator, peak_bits: dict[str, int]) -> tuple[int, list[str]]:
    total = 0
    notes = []
    for name, word in STATE_WORDS.items():
        vals = _flatten(getattr(est, name))
        total += word * len(vals)
        bits = peak_bits.get(name, 0)
        if bits > 8 * word:
            notes.append(f"{name}: peak {bits} bits > declared {8 * word}")
    for name in BIQUADS:
        for f in getattr(est, name):
            total += 4 * len(f.state_q31)
    total += len(est.sat)  # sticky saturation counters, u8
    return total, notes


def _track_bits(est: DamperEstimator, peak: dict[str, int]) -> None:
    for name in STATE_WORDS:
        vals = _flatten(getattr(est, name))
        if vals:
            sign_bit = 0 if name in UNSIGNED else 1
            b = max(abs(x).bit_length() + sign_bit for x in vals)
            peak[name] = max(peak.get(name, 0), b)


# The ride-height monitor's state per corner (declared words, bytes) and its shared state.
MONITOR_WORDS: dict[str, int] = {"x_s32": 4, "r_s32": 4, "held_s16": 2, "age_u8": 1,
                                 "n_u16": 2, "sxx_s64": 8, "srr_s64": 8, "sxr_s64": 8,
                                 "verdict_u8": 1}
MONITOR_SHARED_BYTES = 3  # ticks_u16, the saturation counter (u8)


def monitor_cost(body: list[list[int]], wheel: list[list[int]], ride: list[tuple[int, ...]],
                 fresh: list[tuple[bool, ...]], start: int, ticks: int) -> None:
    """Operation counts per corner and sample of RideMonitor.step (every tick usable), its
    state bytes, and whether every value fits its declared word."""
    mon = RideMonitor()
    ok = (True,) * 4
    for k in range(start):
        mon.step(body[k], wheel[k], ok, ride[k], fresh[k], ok)
    per_tick = []
    judged = []
    peak_ok = True
    for k in range(start, start + ticks):
        OPS.clear()
        rep = mon.step(tuple(CountingInt(x) for x in body[k]),
                       tuple(CountingInt(x) for x in wheel[k]), ok,
                       tuple(CountingInt(x) for x in ride[k]), fresh[k], ok)
        per_tick.append(Counter(OPS))
        judged.append(any(rep))
        for name, word in MONITOR_WORDS.items():
            vals = _flatten(getattr(mon, name))
            bits = 8 * word - (0 if name.endswith(("_u8", "_u16")) else 1)
            peak_ok &= all(abs(int(v)).bit_length() <= bits for v in vals)
    plain = [c for c, j in zip(per_tick, judged, strict=True) if not j]
    print("ride-height monitor per corner and sample (sample path max; a window's end adds "
          "its judgement):")
    for kind in ("mul", "add", "shift", "compare", "div"):
        mx = max(c[kind] for c in plain) / 4
        print(f"  {kind:10s} {mx:6.1f}")
    nbytes = sum(w * len(_flatten(getattr(mon, n))) for n, w in MONITOR_WORDS.items())
    print(f"  state: {nbytes // 4} bytes per corner + {MONITOR_SHARED_BYTES} shared "
          f"({'all values fit' if peak_ok else 'a value exceeds its word'})")


def declared_bytes(obj: Any) -> int:
    """Bytes of the int attributes of `obj` whose names declare their word (`_s16`, `_u32`,
    ...; ecu.core.debug.width_of), nested core objects included (not their parameters)."""
    n = 0
    names = [sl for k in type(obj).__mro__ for sl in getattr(k, "__slots__", ())]
    for name in names + list(getattr(obj, "__dict__", {})):
        v = getattr(obj, name)
        if isinstance(v, int) and not isinstance(v, bool):
            w = width_of(name)
            n += (w[0] + 7) // 8 if w else 0
        elif (type(v).__module__.startswith("ecu.core.")
              and not hasattr(type(v), "__dataclass_params__")):  # parameters are constants
            n += declared_bytes(v)
    return n


def plausibility_bytes() -> int:
    """State bytes of the accelerometer plausibility monitors of one corner."""
    mon = PlausibilityBank()
    return declared_bytes(mon.corners[0])


def constant_bytes(cal: Any) -> int:
    n = 0
    for v in vars(cal).values():
        n += 4 * (len(v) if isinstance(v, tuple) else 1)
    return n


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="simulated drive (s)")
    args = ap.parse_args(argv)
    cal = load_calibration()
    # 650 kg fronts and 560 kg rears rest on their bumpstops, so every corner takes the
    # bumpstop-hinge path (the costlier branch of the sample path)
    r = run(Scenario(road_class="C", speed_kph=60.0, duration_s=args.seconds, seed=1,
                     sensor="mems", health=(0.7, 1.0, 1.0, 0.9),
                     load_kg=(650.0, 650.0, 560.0, 560.0)))
    body = np.stack([r.body_raw[c] for c in r.corners], 1).tolist()
    wheel = np.stack([r.wheel_raw[c] for c in r.corners], 1).tolist()
    n = len(body)
    ok = (True,) * 4
    # the RIDE_HEIGHT values as the node gives them (fresh every 4th tick)
    rides = ride_inputs(r, n)
    assert rides is not None
    ride = [tuple(x) for x in rides[0].tolist()]
    fresh = [tuple(x) for x in rides[1].tolist()]

    # --- measured operation counts (a 20 s stretch after the warm-up, every tick counted)
    _count_dividers()
    est = DamperEstimator(cal)
    start = min(n - 4000, cal.warmup_ticks + 200)
    for k in range(start):
        est.step(tuple(body[k]), tuple(wheel[k]), ok, ride[k], fresh[k])
    peak: dict[str, int] = {}
    per_tick: list[Counter[str]] = []
    solve_ticks = []
    for k in range(start, min(n, start + 4000)):
        OPS.clear()
        # the rms comes from an integer square root once per solve; the ride-height path
        # reads it every sample (damper jacking), so its arithmetic counts too
        est.vrel_rms_q8v = [CountingInt(x) for x in est.vrel_rms_q8v]
        est.step(tuple(CountingInt(x) for x in body[k]), tuple(CountingInt(x) for x in wheel[k]),
                 ok, tuple(CountingInt(x) for x in ride[k]), fresh[k])
        per_tick.append(Counter(OPS))
        solve_ticks.append(est.ticks % (cal.solve_period_ticks >> 1) == 0)
        _track_bits(est, peak)
    kinds = ("mul", "add", "shift", "compare", "logic", "div", "udiv_frac")
    plain = [c for c, s in zip(per_tick, solve_ticks, strict=True) if not s]
    solves = [c for c, s in zip(per_tick, solve_ticks, strict=True) if s]
    print(f"operation counts per corner and sample (measured over {len(per_tick)} ticks, "
          f"4 corners / 2 axles):")
    print(f"  {'kind':10s} {'sample path max':>16s} {'mean incl. solves':>18s} "
          f"{'per solve (1 axle)':>19s}")
    for kind in kinds:
        mx = max(c[kind] for c in plain) / 4
        mean = sum(c[kind] for c in per_tick) / len(per_tick) / 4
        sv = sum(c[kind] for c in solves) / max(1, len(solves)) - sum(
            c[kind] for c in plain) / len(plain)
        print(f"  {kind:10s} {mx:16.1f} {mean:18.1f} {sv:19.0f}")
    print("  (sample path = ticks without a solve; a solve runs once per second per axle)")
    sb, notes = state_bytes(est, peak)
    print(f"state: {sb} bytes for 4 corners = {sb / 4:.0f} bytes per corner "
          f"(declared words; {'all values fit' if not notes else '; '.join(notes)})")
    print(f"constants: {constant_bytes(cal)} bytes of calibration words (4 B each), shared")
    monitor_cost(body, wheel, ride, fresh, start, min(n, start + 4000) - start)
    mon_b = sum(w * len(_flatten(getattr(RideMonitor(), nm))) for nm, w in MONITOR_WORDS.items())
    pl_b = plausibility_bytes()
    print(f"accelerometer plausibility monitors: {pl_b} bytes per corner (declared words)")
    print(f"per corner in all: estimator {sb / 4:.0f} + ride-height monitor {mon_b // 4} + "
          f"plausibility {pl_b} = {sb / 4 + mon_b // 4 + pl_b:.0f} bytes (target <= 512; "
          f"shared words and the DTC memory not included)")

    # --- streaming speed: the whole EcuCore (plausibility, estimator, DTC) and estimator
    inputs = [CoreInput(k, tuple(body[k]), tuple(wheel[k]), ok, 60 * 128, ride[k], fresh[k])
              for k in range(n)]
    core = EcuCore(cal)
    t0 = time.perf_counter()
    for inp in inputs:
        core.step(inp)  # type: ignore[arg-type]
    dt = time.perf_counter() - t0
    sim_s = n / 200
    print(f"EcuCore, 4 corners: {dt / n * 1e6:.1f} us per tick, {sim_s / dt:.1f}x real time "
          f"({sim_s:.0f} s of data in {dt:.2f} s)")
    est = DamperEstimator(cal)
    t0 = time.perf_counter()
    for k in range(n):
        est.step(tuple(body[k]), tuple(wheel[k]), ok, ride[k], fresh[k])
    dt = time.perf_counter() - t0
    print(f"DamperEstimator alone: {dt / n / 4 * 1e6:.1f} us per corner-sample, "
          f"{sim_s / dt:.1f}x real time")


if __name__ == "__main__":
    main()
