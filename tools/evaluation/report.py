"""The campaign report: `report.json` (aggregates) and `report.md`
with PNG figures (matplotlib, Agg backend)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tools.evaluation import indicators, metrics

ECU_FORM_NOTE = ("ECU: the batch form `ecu.batch.BatchEcu` (a numba kernel proven bit-identical to "
                 "the streaming `EcuCore` of ecu/core/pipeline.py by tests/test_ecu_batch.py), "
                 "fed per tick exactly what the live node feeds the streaming core; one run "
                 "per worker process.")
ECU_FORM_NOTE_C = ("ECU: the C core (c/shockbench_core.h, compiled with this machine's C "
                   "compiler by `ecu.c_core.CEcu`; state for state the same as the streaming "
                   "`EcuCore` of ecu/core/pipeline.py by tests/test_c_core.py), fed per tick "
                   "exactly what the live node feeds the streaming core; one run per worker "
                   "process.")
METHOD = [
    "## Method", "",
    "- Runs (`tools/evaluation/campaign.py`): Monte Carlo draws, each from its own seed "
    "(suite seed, run index), over road class A-E, speed 20-140 km/h (constant, ramps, "
    "stop-and-go), sprung load per corner 480-700 kg front (566 kg design), the same range "
    "relative to the design mass at the rear (407-594 kg, 480 kg design), tyre stiffness "
    "+-15 %, spring tolerance "
    "+-5 % per axle, strut friction 0-150 N, top-mount stiffness x0.7-1.5 (10 % rigid), "
    "quarter-car (15 %) or full vehicle, MEMS sensors plus extra noise (0-6 counts rms), "
    "offset (+-0-150 counts per sensor) and a 16 g or 8 g range, 30 % of logs starting "
    "5-60 s into the drive, damper health per corner from 1.0 0.95 0.9 0.85 0.8 0.75 0.7 "
    "0.6 0.5 (30 % of cars all healthy); then the nasty cases (stop-and-go, potholes every "
    "250 m, a long smooth motorway at 130 km/h, 700 kg front / 594 kg rear corners on class "
    "D), each once "
    "healthy and once with worn corners. `shockbench eval --suite S --list` prints them.",
    "- Per damper: the error of the reported health where the state is OK or WORN (final, "
    "and every 1 s), time and distance (from the start of the log) to a confirmed "
    "service-damper DTC (ISO 14229 confirmedDTC bit), false DTCs (confirmed at true health "
    ">= 0.9), seconds in each state. Verdict: 'service' if confirmed, else the state held "
    "longest in the last 30 s.",
    "- Each run's `shockbench simulate ... --log RUN.log && shockbench replay RUN.log --json` "
    "command writes exactly the ECU input of the run (every varied field, start offset and "
    "extra sensor errors included); `shockbench eval --suite S --only RUN` reruns it with "
    "these metrics.", ""]
TARGET_ERROR_P95 = 0.05
TARGET_DETECT_P = 0.95
TARGET_DETECT_KM = 10.0
TARGET_MEDIAN_KM = 5.0


def build(results: Sequence[dict[str, Any]], meta: dict[str, Any],
          calibration: Any = None) -> dict[str, Any]:
    """All aggregates of a campaign (JSON-able); `calibration`: the ECU calibration the runs
    had (its plausible load range), default the live ECU's."""
    rows = metrics.corner_rows(results)
    valid_rows = rows
    err_class = metrics.error_by(valid_rows, lambda r: r["road_class"])
    err_speed = metrics.error_by(valid_rows, lambda r: r["speed_bin"])
    err_all = metrics.error_by(valid_rows, lambda r: "all")["all"]
    det = metrics.detection_target(rows)
    det_free = metrics.detection_target([r for r in rows if not r["near_stop"]])
    det_near = metrics.detection_target([r for r in rows if r["near_stop"]])
    lo, hi = metrics.ECU_LOAD_ENVELOPE_KG
    det_env = metrics.detection_target([r for r in rows if r["in_load_envelope"]])
    det_out = metrics.detection_target([r for r in rows if not r["in_load_envelope"]])
    fa = metrics.false_alarms(rows)
    healthy = [r for r in rows if r["health_true"] >= metrics.HEALTHY_MIN - 1e-9]
    worn = [r for r in rows if r["health_true"] <= metrics.WORN_MAX + 1e-9]
    ecu_side = {
        "detection": round(sum(r["confirmed"] for r in worn) / len(worn), 4) if worn else None,
        "false_alarm": round(sum(r["confirmed"] for r in healthy) / len(healthy), 4)
        if healthy else None,
        "worn": len(worn), "healthy": len(healthy),
    }
    targets = {
        "zero_false_service": {"value": fa["false_dtcs"], "target": "== 0",
                               "pass": fa["false_dtcs"] == 0},
        "detect_probability_A_D_10km": {"value": det["probability"], "target": ">= 0.95",
                                        "pass": det["probability"] is not None
                                        and det["probability"] >= TARGET_DETECT_P},
        "median_distance_to_detect_km": {"value": det["distance_p50_km"], "target": "<= 5",
                                         "pass": det["distance_p50_km"] is not None
                                         and det["distance_p50_km"] <= TARGET_MEDIAN_KM},
        "valid_error_p95": {"value": err_all["samples_p95"], "target": "<= 0.05",
                            "pass": err_all["samples_p95"] is not None
                            and err_all["samples_p95"] <= TARGET_ERROR_P95},
    }
    worst = [{"run_id": r["run_id"], "corner": r["corner"], "health_true": r["health_true"],
              "final_health": r["final_health"], "verdict": r["verdict"],
              "false_dtc": r["false_dtc"], "road_class": r["road_class"], "tag": r["tag"],
              "speed_bin": r["speed_bin"], "command": r["command"]}
             for r in metrics.worst(rows)]
    return {
        "meta": {**meta, "ecu_form": ECU_FORM_NOTE_C if meta.get("ecu_batch_form") == "c"
                 else ECU_FORM_NOTE, "runs": len(results),
                 "corners": len(rows),
                 "ride_height_runs": sum(bool(r.get("spec", {}).get("ride_height"))
                                         for r in results),
                 "distance_km": round(sum(r["metrics"]["distance_km"] for r in results), 3),
                 "driving_h": round(sum(r["metrics"]["driving_s"] for r in results) / 3600, 4)},
        "targets": targets,
        "error_all": err_all,
        "error_by_road_class": err_class,
        "error_by_speed": err_speed,
        "error_by_stop_clearance": metrics.error_by(valid_rows, lambda r: r["clearance_bin"]),
        "detection_curve": metrics.detection_curve(rows),
        "detection_target": det,
        "detection_by_stop_clearance": {
            f"clearance >= {metrics.NEAR_STOP_MM:g} mm": det_free,
            f"clearance < {metrics.NEAR_STOP_MM:g} mm": det_near},
        "detection_by_load_envelope": {
            f"front-equivalent load {lo:g}-{hi:g} kg": det_env,
            "lighter or heavier": det_out},
        "false_alarms": fa,
        "false_sensor_dtcs": metrics.sensor_dtcs(rows),
        "false_amber_lamps": metrics.false_lamps(results),
        "load_dtcs": metrics.load_dtcs(rows, *_calibrated_load_range(calibration)),
        "confusion": metrics.confusion(rows),
        "no_verdict": metrics.no_verdict(rows),
        "state_time_share": metrics.state_time_share(rows),
        "thesis_indicators": indicators.evaluate(results),
        "shockbench_side_by_side": ecu_side,
        "worst_runs": worst,
    }


def _calibrated_load_range(calibration: Any = None
                           ) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """The calibration's (default: the live ECU's) plausible load range per corner (kg):
    min, max."""
    from ecu.calibration_io import load_calibration

    cal = calibration if calibration is not None else load_calibration(None)
    return tuple(cal.ms_min_kg), tuple(cal.ms_max_kg)


# ---- writing -----------------------------------------------------------------------------
def write(report: dict[str, Any], results: Sequence[dict[str, Any]], out_dir: Path) -> Path:
    """report.json, the figures and report.md into out_dir; returns report.md."""
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "report.json").write_text(json.dumps(report, indent=1) + "\n")
    figures = write_figures(report, results, out_dir)
    md = out_dir / "report.md"
    md.write_text(markdown(report, figures))
    return md


def publish(report_md: Path, target_md: Path) -> Path:
    """Copy report.md to target_md (e.g. docs/results.md) and its figures to a folder named
    after it (docs/results/), links rewritten; report.json goes along."""
    import re
    import shutil

    fig_dir = target_md.with_suffix("")
    fig_dir.mkdir(parents=True, exist_ok=True)
    text = report_md.read_text()
    for name in re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", text):
        shutil.copyfile(report_md.parent / name, fig_dir / name)
        text = text.replace(f"]({name})", f"]({fig_dir.name}/{name})")
    shutil.copyfile(report_md.parent / "report.json", fig_dir / "report.json")
    target_md.write_text(text)
    return target_md


def _f(x: Any, nd: int = 3) -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        return f"{x:.{nd}f}"
    return str(x)


def _table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(_f(v) for v in row) + " |" for row in rows]
    return out + [""]


def markdown(rep: dict[str, Any], figures: dict[str, str]) -> str:
    m = rep["meta"]
    L = [f"# Shockbench evaluation: {m['suite']} suite", "",
         f"- Command: `{m['command']}`", f"- Date: {m['date']}; code: {m.get('code', '-')}",
         f"- {m['runs']} runs, {m['corners']} dampers, {m['distance_km']:.1f} km, "
         f"{m['driving_h']:.2f} h of driving; wall time {m.get('wall_s', 0):.0f} s on "
         f"{m.get('jobs', 1)} processes",
         f"- ECU calibration: {m.get('calibration', 'ecu/calibration/default.json')}",
         f"- {m['ecu_form']}",
         "- Ground truth (damper health, distance) comes from the plant; the ECU sees only "
         "the int16 accelerometer counts, the VEHICLE_SPEED raw value and the RIDE_HEIGHT "
         f"values of the cars that have ride-height sensors: {m.get('ride_height_runs', 0)} "
         f"of {m['runs']} runs (`--no-ride-height`: none).", "",
         *METHOD, "## Targets", ""]
    L += _table(["target", "value", "required", "met"],
                [[k, v["value"], v["target"], v["pass"]] for k, v in rep["targets"].items()])
    e = rep["error_all"]
    L += ["## Health error (|estimate - truth|, where the ECU reports OK or WORN)", "",
          f"All dampers: final p50 {_f(e['final_p50'])}, p95 {_f(e['final_p95'])} "
          f"({e['with_estimate']} of {e['corners']} with a final estimate); every valid 1 s "
          f"sample: p50 {_f(e['samples_p50'])}, p95 {_f(e['samples_p95'])} "
          f"({e['samples']} samples).", ""]
    for title, key in (("road class", "error_by_road_class"), ("speed (km/h)", "error_by_speed"),
                       ("static clearance to the bumpstop", "error_by_stop_clearance")):
        if key not in rep:
            continue
        L += [f"By {title}:", ""]
        L += _table([title, "dampers", "with estimate", "final p50", "final p95",
                     "samples p50", "samples p95"],
                    [[g, v["corners"], v["with_estimate"], v["final_p50"], v["final_p95"],
                      v["samples_p50"], v["samples_p95"]] for g, v in rep[key].items()])
    L += [f"![health error]({figures['error']})", "",
          f"![error over distance]({figures['error_distance']})", ""]
    d = rep["detection_target"]
    L += ["## Detection (confirmed service-damper DTC)", "",
          f"h <= 0.75 on classes {d['classes']}: {d['detected']} of {d['corners']} detected "
          f"within {d['max_km']:g} km (p = {_f(d['probability'])}), median distance "
          f"{_f(d['distance_p50_km'])} km. These runs cover {_f(d['run_km_min'], 1)} km at "
          f"least, {_f(d['run_km_p50'], 1)} km median (a run shorter than "
          f"{d['max_km']:g} km counts as a miss if it ends undetected).", ""]
    L += _table(["true health", "dampers", "detected <= 10 km", "probability",
                 "distance p50 (km)", "distance p90 (km)"],
                [[v["health"], v["corners"], v["detected"], v["probability"],
                  v["distance_p50_km"], v["distance_p90_km"]]
                 for v in rep["detection_curve"].values()])
    L += [f"![detection]({figures['detection']})", ""]
    lo, hi = metrics.ECU_LOAD_ENVELOPE_KG
    for key, group, intro in (
            ("detection_by_stop_clearance", "static clearance",
             "By the corner's static clearance to its jounce bumper (ground truth, from the "
             "run's load and spring: a heavy corner near or on its bumpstop may get no "
             "verdict, never a false one):"),
            ("detection_by_load_envelope", "sprung load",
             f"Inside and outside the ECU requirement's load range ({lo:g}-{hi:g} kg front; a "
             "rear corner counts by its load scaled by the design masses, 566 / 480 kg):")):
        if key in rep:
            L += [intro, ""]
            L += _table([group, "dampers h <= 0.75 (A-D)", "detected <= 10 km",
                         "probability", "distance p50 (km)"],
                        [[k, v["corners"], v["detected"], v["probability"],
                          v["distance_p50_km"]] for k, v in rep[key].items()])
    fa = rep["false_alarms"]
    L += ["## False alarms (true health >= 0.9)", "",
          f"{fa['false_dtcs']} false service-damper DTCs on {fa['healthy_corners']} healthy "
          f"dampers over {fa['corner_hours']:.2f} damper-hours of driving: "
          f"{_f(fa['per_1000_h'], 1)} per 1,000 h (95 % upper bound "
          f"{_f(fa['per_1000_h_upper95'], 1)} per 1,000 h)."
          + (f" Runs: {', '.join(fa['runs'])}." if fa["runs"] else ""), ""]
    sd = rep.get("false_sensor_dtcs")
    if sd and sd["corners"]:
        L += [f"Sensor-plausibility DTCs (no sensor of the campaign is faulty, so each is "
              f"false): {sd['with_sensor_dtc']} of {sd['corners']} corners"
              + (f", runs {', '.join(sd['runs'])}." if sd["runs"] else "."), ""]
    ld = rep.get("load_dtcs")
    if ld and any(v["corners"] for v in ld.values()):
        L += ["Load DTCs confirmed (load outside the ECU's calibrated range, a stored "
              "diagnostic without lamp): "
              + "; ".join(f"{v['with_load_dtc']} of {v['corners']} corners whose true load "
                          f"is {k}" for k, v in ld.items()) + ".", ""]
    lamp = rep.get("false_amber_lamps")
    if lamp and lamp["healthy_cars"]:
        L += [f"Amber lamp on at the end of the drive with every damper at h >= 0.9: "
              f"{lamp['lamp_on']} of {lamp['healthy_cars']} cars"
              + (f", runs {', '.join(lamp['runs'])}." if lamp["runs"] else "."), ""]
    L += ["## Verdicts against truth", "",
          "Verdict: 'service' if the DTC was confirmed, else the state held longest in the "
          f"last {metrics.VERDICT_WINDOW_S:g} s.", ""]
    verdicts = list(metrics.VERDICTS)
    L += _table(["truth \\ verdict", *verdicts],
                [[t, *[row[v] for v in verdicts]] for t, row in rep["confusion"].items()])
    L += ["## When there is no verdict", "",
          "Share of time in NOT_ENOUGH_EXCITATION / ROAD_TOO_ROUGH and dampers whose verdict is "
          "that state, by road class, speed and case:", ""]
    L += _table(["group", "dampers", "time NEE", "time RTR", "verdict NEE", "verdict RTR"],
                [[g, v["corners"], v["time_not_enough_excitation"], v["time_road_too_rough"],
                  v["verdict_not_enough_excitation"], v["verdict_road_too_rough"]]
                 for g, v in rep["no_verdict"].items()])
    L += ["Share of damper-time in each ECU state: " + ", ".join(
        f"{s} {v:.1%}" for s, v in rep["state_time_share"].items()), "",
          f"![states]({figures['states']})", ""]
    s = rep["shockbench_side_by_side"]
    L += ["## Shockbench against the thesis's candidate indicators", "",
          "Same runs, same dampers: worn = h <= 0.75, healthy = h >= 0.9. Each indicator gets "
          "its best single threshold found on these runs (maximum detection - false alarm), "
          "computed over the whole run from the plant's true displacements and velocities "
          "(a kinder test than any car allows); Shockbench's DTC needs no tuning on them.", ""]
    rows = [["Shockbench ECU (confirmed DTC)", "-", s["detection"], s["false_alarm"], "-"]]
    for k, v in rep["thesis_indicators"].items():
        thr = None if v["threshold"] is None else f"{v['side']} {v['threshold']:.4g}"
        rows.append([indicators.LABELS[k], thr, v["detection"], v["false_alarm"],
                     v["detection_at_zero_false_alarm"]])
    L += _table(["method", "threshold", "detection", "false alarm",
                 "detection at 0 false alarms"], rows)
    L += [f"![indicators]({figures['indicators']})", "",
          "## Worst runs", ""]
    L += _table(["run", "corner", "true h", "final estimate", "verdict", "false DTC", "road",
                 "speed", "case"],
                [[w["run_id"], w["corner"], w["health_true"], w["final_health"], w["verdict"],
                  w["false_dtc"], w["road_class"], w["speed_bin"], w["tag"]]
                 for w in rep["worst_runs"]])
    L += ["Reproduce:", ""]
    L += [f"- {w['run_id']}: `{w['command']}`" for w in rep["worst_runs"]]
    return "\n".join(L) + "\n"


def write_figures(rep: dict[str, Any], results: Sequence[dict[str, Any]], out: Path
                  ) -> dict[str, str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = metrics.corner_rows(results)
    names = {"error": "error.png", "error_distance": "error_distance.png",
             "detection": "detection.png", "states": "states.png",
             "indicators": "indicators.png"}

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
    for ax, key, title in ((axes[0], "error_by_road_class", "road class"),
                           (axes[1], "error_by_speed", "speed (km/h)")):
        groups = list(rep[key])
        x = np.arange(len(groups))
        p50 = [rep[key][g]["samples_p50"] or 0.0 for g in groups]
        p95 = [rep[key][g]["samples_p95"] or 0.0 for g in groups]
        ax.bar(x - 0.2, p50, 0.4, label="median")
        ax.bar(x + 0.2, p95, 0.4, label="p95")
        for xi, g in zip(x, groups, strict=True):
            if rep[key][g]["samples_p95"] is None:
                ax.text(xi, 0.002, "no valid\nestimate", ha="center", va="bottom", fontsize=7)
        ax.axhline(TARGET_ERROR_P95, color="k", ls="--", lw=1, label="target p95")
        ax.set_xticks(x, groups)
        ax.set_xlabel(title)
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_ylabel("|health error| (valid estimates)")
    axes[0].legend()
    fig.tight_layout()
    fig.savefig(out / names["error"], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 3.8))
    pts = [(s[1], abs(s[3] - r["health_true"])) for r in rows for s in r["series"]
           if s[3] is not None]
    if pts:
        d, e = np.array(pts).T
        edges = np.linspace(0.0, max(float(d.max()), 0.1), 21)
        mid, q50, q95 = [], [], []
        for a, b in zip(edges[:-1], edges[1:], strict=True):
            sel = e[(d >= a) & (d < b)]
            if sel.size:
                mid.append(0.5 * (a + b))
                q50.append(np.median(sel))
                q95.append(np.quantile(sel, 0.95))
        ax.plot(mid, q50, "o-", label="median")
        ax.plot(mid, q95, "s-", label="p95")
    ax.axhline(TARGET_ERROR_P95, color="k", ls="--", lw=1, label="target p95")
    ax.set_xlabel("distance since the log started (km)")
    ax.set_ylabel("|health error| (valid estimates)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / names["error_distance"], dpi=110)
    plt.close(fig)

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8))
    curve = list(rep["detection_curve"].values())
    h = [c["health"] for c in curve]
    a1.plot(h, [c["probability"] for c in curve], "o-")
    a1.axvspan(0.45, 0.75, color="r", alpha=0.07, label="must detect")
    a1.axvspan(0.9, 1.05, color="g", alpha=0.07, label="must not")
    a1.axhline(TARGET_DETECT_P, color="k", ls="--", lw=1)
    a1.set_xlabel("true damper health")
    a1.set_ylabel("P(confirmed DTC within 10 km)")
    a1.set_ylim(-0.05, 1.05)
    a1.grid(alpha=0.3)
    a1.legend(loc="center right")
    for r in rows:
        if r["confirmed"]:
            a2.plot(r["health_true"], r["detect_distance_km"], "k.", alpha=0.5)
    a2.plot(h, [c["distance_p50_km"] if c["distance_p50_km"] is not None else np.nan
                for c in curve], "o-", label="median")
    a2.axhline(TARGET_MEDIAN_KM, color="k", ls="--", lw=1, label="target median")
    a2.set_xlabel("true damper health")
    a2.set_ylabel("distance to confirmed DTC (km)")
    a2.grid(alpha=0.3)
    a2.legend()
    fig.tight_layout()
    fig.savefig(out / names["detection"], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(8, 3.8))
    classes = sorted({r["road_class"] for r in rows})
    states = list(metrics.STATE_NAMES.values())
    bottom = np.zeros(len(classes))
    for s in states:
        share = []
        for c in classes:
            rs = [r for r in rows if r["road_class"] == c]
            tot = sum(sum(r["state_time_s"].values()) for r in rs) or 1.0
            share.append(sum(r["state_time_s"].get(s, 0.0) for r in rs) / tot)
        if any(share):
            ax.bar(classes, share, bottom=bottom, label=s)
            bottom += np.array(share)
    ax.set_xlabel("road class")
    ax.set_ylabel("share of damper-time")
    ax.legend(fontsize=7, bbox_to_anchor=(1.01, 1), loc="upper left")
    fig.tight_layout()
    fig.savefig(out / names["states"], dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(1, 4, figsize=(14, 3.6))
    for ax, k in zip(axes, indicators.INDICATORS, strict=True):
        for c in classes:
            xs, ys = [], []
            for r in results:
                if r["spec"]["road_class"] != c:
                    continue
                for cm, ind in zip(r["metrics"]["corners"], r["indicators"], strict=True):
                    xs.append(cm["health_true"])
                    ys.append(ind[k])
            ax.plot(xs, ys, ".", label=c, alpha=0.7)
        thr = rep["thesis_indicators"][k]["threshold"]
        if thr is not None:
            ax.axhline(thr, color="k", ls="--", lw=1)
        ax.set_title(indicators.LABELS[k], fontsize=9)
        ax.set_xlabel("true health")
        ax.set_yscale("log")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, title="road")
    fig.tight_layout()
    fig.savefig(out / names["indicators"], dpi=110)
    plt.close(fig)
    return names
