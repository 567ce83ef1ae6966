"""Metrics against the plant's truth: per run (from an EcuTrace) and over a campaign.

Per corner of a run: final and time-resolved health error (only where the ECU reports a
valid estimate, state OK or WORN), time and distance to a confirmed service-damper DTC,
false DTC (confirmed on a damper of true health >= 0.9), seconds in each ECU state, and the
verdict. Over runs: error quantiles by group, the detection curve by true health, false
alarms per 1,000 h, the confusion table of verdicts against truth.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from itertools import pairwise
from typing import Any

import numpy as np

from dbc import CORNERS, codec

STATE_NAMES: dict[int, str] = codec.damper_state_names()
VALID_STATES = frozenset(k for k, v in STATE_NAMES.items() if v in ("OK", "WORN"))
HEALTHY_MIN = 0.9  # true health >= this: a service-damper DTC is false
WORN_MAX = 0.75  # true health <= this: must be detected
VERDICT_WINDOW_S = 30.0  # the verdict is the state held most in the last 30 s
SERIES_EVERY_S = 1.0  # time-resolved series resolution
VERDICTS = ("ok", "service", "not enough excitation", "road too rough", "worn, not confirmed",
            "no verdict (load)", "sensor fault", "learning")
TRUTH_CLASSES = ("healthy (h >= 0.9)", "marginal (0.75 < h < 0.9)", "worn (h <= 0.75)")
_VERDICT_OF_STATE = {"OK": "ok", "WORN": "worn, not confirmed",
                     "NOT_ENOUGH_EXCITATION": "not enough excitation",
                     "ROAD_TOO_ROUGH": "road too rough", "NO_VERDICT_LOAD": "no verdict (load)",
                     "SENSOR_FAULT": "sensor fault", "INIT": "learning", "LEARNING": "learning"}


def truth_class(h: float) -> str:
    if h >= HEALTHY_MIN - 1e-9:
        return TRUTH_CLASSES[0]
    if h <= WORN_MAX + 1e-9:
        return TRUTH_CLASSES[2]
    return TRUTH_CLASSES[1]


def distance_km(speed_kph: np.ndarray, rate_hz: float = 200.0) -> np.ndarray:
    """Distance at the start of each sample, km (rectangle rule over the samples before)."""
    v = np.asarray(speed_kph, dtype=float)
    return np.concatenate(([0.0], np.cumsum(v[:-1]))) / 3600.0 / rate_hz


def _state_name(s: int) -> str:
    return STATE_NAMES.get(int(s), str(int(s)))


def corner_metrics(trace: Any, c: int, h_true: float, dist_at_row_km: np.ndarray,
                   dt_row_s: float) -> dict[str, Any]:
    """Metrics of corner `c` (0..3) from the trace rows."""
    t = trace.time_s
    state = trace.state[:, c]
    est = trace.health()[:, c]
    valid = np.isin(state, list(VALID_STATES))
    err = np.abs(est - h_true)
    confirmed = trace.confirmed[:, c]
    first = int(np.argmax(confirmed)) if confirmed.any() else None
    states, counts = np.unique(state, return_counts=True)
    state_time = {_state_name(s): round(float(n) * dt_row_s, 3)
                  for s, n in zip(states, counts, strict=True)}
    tail = t >= t[-1] - VERDICT_WINDOW_S if t.size else np.zeros(0, bool)
    if confirmed.any():
        verdict = "service"
    elif t.size:
        ts, tc = np.unique(state[tail], return_counts=True)
        verdict = _VERDICT_OF_STATE.get(_state_name(ts[int(np.argmax(tc))]), "learning")
    else:
        verdict = "learning"
    every = max(1, int(round(SERIES_EVERY_S / dt_row_s)))
    idx = np.arange(0, t.size, every)
    series = [[round(float(t[i]), 2), round(float(dist_at_row_km[i]), 4), int(state[i]),
               round(float(est[i]), 4) if valid[i] else None] for i in idx]
    last_valid = np.flatnonzero(valid)
    final = float(est[last_valid[-1]]) if last_valid.size else None
    sensor = getattr(trace, "sensor_dtc_confirmed", None)
    load_dtc = getattr(trace, "load_dtc_confirmed", None)
    return {
        "corner": CORNERS[c], "health_true": h_true, "truth_class": truth_class(h_true),
        "final_state": _state_name(state[-1]) if t.size else "INIT",
        "final_health": None if final is None else round(final, 4),
        "final_error": None if final is None else round(final - h_true, 4),
        "valid_fraction": round(float(valid.mean()) if t.size else 0.0, 4),
        "valid_error_p50": round(float(np.median(err[valid])), 4) if valid.any() else None,
        "valid_error_p95": round(float(np.quantile(err[valid], 0.95)), 4) if valid.any()
        else None,
        "valid_error_max": round(float(err[valid].max()), 4) if valid.any() else None,
        "confirmed": bool(confirmed.any()),
        "detect_time_s": None if first is None else round(float(t[first]), 3),
        "detect_distance_km": None if first is None else round(float(dist_at_row_km[first]), 4),
        "false_dtc": bool(confirmed.any() and h_true >= HEALTHY_MIN - 1e-9),
        "sensor_dtc": None if sensor is None else bool(sensor[c]),
        "load_dtc": None if load_dtc is None else bool(load_dtc[c]),
        "state_time_s": state_time,
        "verdict": verdict,
        "series": series,
    }


def run_metrics(trace: Any, speed_kph: np.ndarray, health: Sequence[float],
                rate_hz: float = 200.0) -> dict[str, Any]:
    """Every corner's metrics plus the run's duration, distance and driving time."""
    dist = distance_km(speed_kph, rate_hz)
    ticks = np.asarray(trace.tick, dtype=int)
    dist_rows = dist[np.clip(ticks, 0, dist.size - 1)] if dist.size else np.zeros(ticks.size)
    dt_row = float(np.median(np.diff(ticks))) / rate_hz if ticks.size > 1 else 0.1
    v = np.asarray(speed_kph, dtype=float)
    return {
        "duration_s": round(v.size / rate_hz, 3),
        "distance_km": round(float(v.sum()) / 3600.0 / rate_hz, 4),
        "driving_s": round(float(np.count_nonzero(v > 0.5)) / rate_hz, 3),
        "amber_lamp_final": getattr(trace, "amber_lamp_final", None),
        "corners": [corner_metrics(trace, c, float(health[c]), dist_rows, dt_row)
                    for c in range(len(CORNERS))],
    }


# ---- over a campaign ---------------------------------------------------------------------
def speed_bin(spec: dict[str, Any]) -> str:
    """'20-60', '60-100', '100-140' km/h by the profile's mean, or 'stop-and-go'."""
    p = str(spec["speed_profile"])
    if p.startswith("stopgo"):
        return "stop-and-go"
    fields = [float(x) for x in p.split(":")[1:3]] if p.startswith("ramp") else [float(p)]
    kph = float(np.mean(fields))
    return "20-60" if kph < 60 else "60-100" if kph < 100 else "100-140"


NEAR_STOP_MM = 7.0  # static clearance to the jounce bumper below this: "near the stop"


def _corner_load(spec: dict[str, Any], corner: str) -> tuple[float, Any]:
    """The run's sprung load on `corner` (kg; its design mass if the run leaves it unset)
    and the corner's design parameters (plant.params.CornerParams)."""
    from plant.params import FRONT_CORNER, REAR_CORNER

    base = FRONT_CORNER if corner.startswith("F") else REAR_CORNER
    key = "load_front_kg" if corner.startswith("F") else "load_rear_kg"
    return float(spec.get(key) or base.ms_kg), base


def stop_clearance_mm(spec: dict[str, Any], corner: str) -> float:
    """Ground truth: the corner's static clearance to its jounce bumper (mm; negative =
    resting on it, read off the spring alone), from the run's load and spring tolerance."""
    from plant.params import GRAVITY_MPS2, BumpstopParams

    load, base = _corner_load(spec, corner)
    ks = base.ks_n_per_m * float(spec.get("spring_scale_front" if corner.startswith("F")
                                          else "spring_scale_rear", 1.0) or 1.0)
    sag_m = (load - base.ms_kg) * GRAVITY_MPS2 / ks
    return round(1000.0 * (BumpstopParams().free_travel_m - sag_m), 2)


#: Issue #4's front load range (kg); rear corners are compared at the same load relative to
#: their design mass (`front_equivalent_load_kg`).
ECU_LOAD_ENVELOPE_KG = (500.0, 640.0)
#: Static-clearance groups (mm) for the error and detection tables, lower edges.
CLEARANCE_BIN_EDGES_MM = (0.0, 7.0, 15.0, 25.0)


def front_equivalent_load_kg(spec: dict[str, Any], corner: str) -> float:
    """Ground truth: the corner's sprung load, scaled at the rear by the design masses
    (566 / 480) to the front load it corresponds to (the campaign draws both that way)."""
    from plant.params import FRONT_CORNER

    load, base = _corner_load(spec, corner)
    return round(load * FRONT_CORNER.ms_kg / base.ms_kg, 1)


def clearance_bin(clearance_mm: float) -> str:
    """The static-clearance group of a corner ('on the stop', '0-7 mm', ..., '>= 25 mm')."""
    edges = CLEARANCE_BIN_EDGES_MM
    if clearance_mm < edges[0]:
        return "on the stop (< 0 mm)"
    for lo, hi in pairwise(edges):
        if clearance_mm < hi:
            return f"{lo:g}-{hi:g} mm"
    return f">= {edges[-1]:g} mm"


CLEARANCE_BINS = tuple(clearance_bin(mm) for mm in (-1.0, *CLEARANCE_BIN_EDGES_MM))


def corner_rows(results: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """One flat row per corner of each run (run fields + corner metrics)."""
    rows = []
    lo, hi = ECU_LOAD_ENVELOPE_KG
    for r in results:
        spec, m = r["spec"], r["metrics"]
        for cm in m["corners"]:
            clearance = stop_clearance_mm(spec, cm["corner"])
            load_kg = _corner_load(spec, cm["corner"])[0]
            load_eq = front_equivalent_load_kg(spec, cm["corner"])
            rows.append({**cm, "run_id": r["run_id"], "road_class": spec["road_class"],
                         "stop_clearance_mm": clearance,
                         "near_stop": clearance < NEAR_STOP_MM,
                         "clearance_bin": clearance_bin(clearance),
                         "load_kg": load_kg, "load_front_equiv_kg": load_eq,
                         "in_load_envelope": lo <= load_eq <= hi,
                         "speed_bin": speed_bin(spec), "tag": spec["tag"], "model": spec["model"],
                         "distance_km": m["distance_km"], "driving_s": m["driving_s"],
                         "duration_s": m["duration_s"], "command": r.get("command", "")})
    return rows


SPEED_BINS = ("20-60", "60-100", "100-140", "stop-and-go")


def group_order(g: str) -> tuple[int, str]:
    """Speed and clearance bins in their order, anything else alphabetically."""
    if g in SPEED_BINS:
        return (SPEED_BINS.index(g), g)
    return (CLEARANCE_BINS.index(g), g) if g in CLEARANCE_BINS else (-1, g)


def _q(x: Sequence[float], q: float) -> float | None:
    return round(float(np.quantile(np.asarray(x, dtype=float), q)), 4) if len(x) else None


def error_by(rows: Sequence[dict[str, Any]], key: Callable[[dict[str, Any]], str]
             ) -> dict[str, dict[str, Any]]:
    """Health error by group: final |error| (median, p95) over corners with a valid final
    estimate, and time-resolved |error| (median, p95) over every valid 1 s sample."""
    groups: dict[str, list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault(key(row), []).append(row)
    out = {}
    for g in sorted(groups, key=group_order):
        rs = groups[g]
        final = [abs(r["final_error"]) for r in rs if r["final_error"] is not None]
        samples = [abs(s[3] - r["health_true"]) for r in rs for s in r["series"]
                   if s[3] is not None]
        out[g] = {"corners": len(rs), "with_estimate": len(final),
                  "final_p50": _q(final, 0.5), "final_p95": _q(final, 0.95),
                  "samples": len(samples), "samples_p50": _q(samples, 0.5),
                  "samples_p95": _q(samples, 0.95)}
    return out


def detection_curve(rows: Sequence[dict[str, Any]], max_km: float = 10.0
                    ) -> dict[str, dict[str, Any]]:
    """By true health: corners, detected within max_km, probability, distance (median, p90
    over the detected). Keys are the health values as text ('0.7')."""
    levels: dict[float, list[dict[str, Any]]] = {}
    for r in rows:
        levels.setdefault(round(r["health_true"], 4), []).append(r)
    out = {}
    for h in sorted(levels):
        rs = levels[h]
        d = [r["detect_distance_km"] for r in rs
             if r["confirmed"] and r["detect_distance_km"] <= max_km]
        out[f"{h:g}"] = {"health": h, "corners": len(rs), "detected": len(d),
                         "probability": round(len(d) / len(rs), 4),
                         "distance_p50_km": _q(d, 0.5), "distance_p90_km": _q(d, 0.9)}
    return out


def detection_target(rows: Sequence[dict[str, Any]], classes: str = "ABCD",
                     max_km: float = 10.0) -> dict[str, Any]:
    """Detection of h <= 0.75 on the given road classes within max_km."""
    rs = [r for r in rows if r["health_true"] <= WORN_MAX + 1e-9 and r["road_class"] in classes]
    d = [r["detect_distance_km"] for r in rs if r["confirmed"]
         and r["detect_distance_km"] <= max_km]
    km = [min(r["distance_km"], max_km) for r in rs]
    return {"corners": len(rs), "detected": len(d),
            "probability": round(len(d) / len(rs), 4) if rs else None,
            "distance_p50_km": _q(d, 0.5), "classes": classes, "max_km": max_km,
            "run_km_min": _q(km, 0.0), "run_km_p50": _q(km, 0.5)}


def false_alarms(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """False service-damper DTCs on dampers of true health >= 0.9, per 1,000 h of driving
    (corner-hours: each healthy damper's driving time counts), with the 95 % upper bound
    (Poisson; 3 / T for zero events)."""
    rs = [r for r in rows if r["health_true"] >= HEALTHY_MIN - 1e-9]
    events = sum(1 for r in rs if r["false_dtc"])
    hours = sum(r["driving_s"] for r in rs) / 3600.0
    from scipy.stats import chi2

    upper = float(chi2.ppf(0.95, 2 * (events + 1)) / 2.0)  # exact Poisson upper bound
    return {"healthy_corners": len(rs), "false_dtcs": events,
            "corner_hours": round(hours, 4),
            "per_1000_h": round(1000.0 * events / hours, 3) if hours else None,
            "per_1000_h_upper95": round(1000.0 * upper / hours, 3) if hours else None,
            "runs": sorted({r["run_id"] for r in rs if r["false_dtc"]})}


def sensor_dtcs(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Corners with a confirmed sensor-plausibility DTC (signal lost, E2E, stuck, saturated,
    level): every one is false in a campaign, whose sensors never fail."""
    known = [r for r in rows if r.get("sensor_dtc") is not None]
    bad = [r for r in known if r["sensor_dtc"]]
    return {"corners": len(known), "with_sensor_dtc": len(bad),
            "runs": sorted({r["run_id"] for r in bad})}


def load_dtcs(rows: Sequence[dict[str, Any]], min_kg: Sequence[float],
              max_kg: Sequence[float]) -> dict[str, dict[str, Any]]:
    """Corners ending with a confirmed load DTC, split by whether their true load lies
    inside the ECU's calibrated range (`min_kg`, `max_kg` per corner, FL FR RL RR), where
    the DTC is false, or outside, where it is right."""
    out: dict[str, dict[str, Any]] = {}
    for key, inside in (("inside the calibrated range", True), ("outside it", False)):
        rs = [r for r in rows if r.get("load_dtc") is not None
              and (min_kg[CORNERS.index(r["corner"])] <= r["load_kg"]
                   <= max_kg[CORNERS.index(r["corner"])]) == inside]
        bad = [r for r in rs if r["load_dtc"]]
        out[key] = {"corners": len(rs), "with_load_dtc": len(bad)}
    return out


def false_lamps(results: Iterable[dict[str, Any]]) -> dict[str, Any]:
    """Cars with every damper of true health >= 0.9 whose amber lamp is on at the end of the
    log (no campaign sensor is faulty, so each is a false warning to the driver)."""
    cars = [r for r in results if r["metrics"].get("amber_lamp_final") is not None
            and all(c["health_true"] >= HEALTHY_MIN - 1e-9 for c in r["metrics"]["corners"])]
    on = [r["run_id"] for r in cars if r["metrics"]["amber_lamp_final"]]
    return {"healthy_cars": len(cars), "lamp_on": len(on), "runs": sorted(on)}


def confusion(rows: Sequence[dict[str, Any]]) -> dict[str, dict[str, int]]:
    """Counts of verdicts (columns, VERDICTS) per truth class (rows, TRUTH_CLASSES)."""
    table = {t: dict.fromkeys(VERDICTS, 0) for t in TRUTH_CLASSES}
    for r in rows:
        table[r["truth_class"]][r["verdict"]] += 1
    return table


def no_verdict(rows: Sequence[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Where the ECU gives no verdict: by road class and speed bin, the share of time in
    NOT_ENOUGH_EXCITATION and ROAD_TOO_ROUGH and how many corners end with that verdict."""
    out: dict[str, dict[str, Any]] = {}
    for key in ("road_class", "speed_bin", "tag"):
        groups: dict[str, list[dict[str, Any]]] = {}
        for r in rows:
            groups.setdefault(str(r[key]), []).append(r)
        for g in sorted(groups, key=group_order):
            rs = groups[g]
            total = sum(sum(r["state_time_s"].values()) for r in rs) or 1.0
            nee = sum(r["state_time_s"].get("NOT_ENOUGH_EXCITATION", 0.0) for r in rs)
            rtr = sum(r["state_time_s"].get("ROAD_TOO_ROUGH", 0.0) for r in rs)
            out[f"{key}={g}"] = {
                "corners": len(rs),
                "time_not_enough_excitation": round(nee / total, 4),
                "time_road_too_rough": round(rtr / total, 4),
                "verdict_not_enough_excitation": sum(
                    r["verdict"] == "not enough excitation" for r in rs),
                "verdict_road_too_rough": sum(r["verdict"] == "road too rough" for r in rs),
            }
    return out


def state_time_share(rows: Sequence[dict[str, Any]]) -> dict[str, float]:
    total: dict[str, float] = {}
    for r in rows:
        for s, v in r["state_time_s"].items():
            total[s] = total.get(s, 0.0) + v
    n = sum(total.values()) or 1.0
    return {s: round(v / n, 4) for s, v in sorted(total.items())}


def badness(row: dict[str, Any]) -> float:
    """Ranks corners for 'worst runs': false DTC > missed worn damper > error size."""
    score = 0.0
    if row["false_dtc"]:
        score += 100.0
    if row["health_true"] <= WORN_MAX + 1e-9 and not row["confirmed"]:
        score += 10.0
    if row["final_error"] is not None:
        score += abs(row["final_error"])
    if row["valid_error_max"] is not None:
        score += 0.1 * row["valid_error_max"]
    return score


def worst(rows: Sequence[dict[str, Any]], n: int = 10) -> list[dict[str, Any]]:
    """The n worst corners (one per run), worst first."""
    best_per_run: dict[str, dict[str, Any]] = {}
    for r in rows:
        cur = best_per_run.get(r["run_id"])
        if cur is None or badness(r) > badness(cur):
            best_per_run[r["run_id"]] = r
    ranked = sorted(best_per_run.values(), key=lambda r: (-badness(r), r["run_id"]))
    return ranked[:n]
