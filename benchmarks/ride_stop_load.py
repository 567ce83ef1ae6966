"""The ride-height load on rough roads: what the bumpstop's contacts do to the mean travel.

    python benchmarks/ride_stop_load.py [--jobs 2] [--second-sim]   (about 2 min; 6 min)

The ECU reads a corner's load from its mean ride height through the nominal spring
(docs/estimator.md, "Ride height"). The mean force balance while driving is

    Ks * mean(x) + mean(F_stop(x)) - h * J(sigma) = (m - m_design) * g

(x the compression from the design ride height, J the rebound-heavy damper's mean pull
for a Gaussian relative velocity of rms sigma). The ECU keeps the first term and the
jacking, faded out on rough roads and near the stop; it has no stop term, so where the
stop is reached the load reads light. This script measures, per 30 s window of every run
(after the first 6 s), the load error of four readings of the same ride values against
the true load:

- `mean`: design load + mean(x) Ks / g;
- `mean - jacking`: the mean less the full J(sigma) / Ks (sigma the true relative-velocity
  rms, nominal health);
- `stop push`: each value first gains (x - contact) k_stop / Ks beyond the stop's first
  contact (the spring travel that carries the same force, the ECU's nominal 60 N/mm soft
  stage);
- `push - jacking`: both.

It prints the median and the 5-95 % range of load / true load - 1 by the window's share of
ride values beyond the contact and by sigma. `--second-sim` also runs the second
simulator's regular grid and its heavy stress grid (fronts of 660-700 kg on their stops),
whose soft stop is 40 N/mm, not the ECU's 60. Float arithmetic, the ECU's calibration
constants; no ECU state is run.
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import second_simulator  # noqa: E402  (benchmarks/, this script's directory)
from velocity_phase import CORNERS, _counts, _plant_view  # noqa: E402

from dbc import accel_sample_rate_hz  # noqa: E402
from ecu.calibration_design import VehicleData, jacking_force_n  # noqa: E402
from ecu.calibration_io import load_calibration  # noqa: E402
from ecu.core.calibration import Calibration  # noqa: E402
from tests import second_sim  # noqa: E402
from tools.evaluation.campaign import suite_runs  # noqa: E402

WINDOW_S = 30.0
SKIP_S = 6.0
READINGS = ("mean", "mean - jacking", "stop push", "push - jacking")
CONTACT_BINS = ((0.0, 0.001), (0.001, 0.05), (0.05, 0.2), (0.2, 0.5), (0.5, 1.01))
SIGMA_BINS_MPS = ((0.0, 0.15), (0.15, 0.40), (0.40, 9.0))


def windows(ride_raw: np.ndarray, fresh: np.ndarray, vrel_mps: np.ndarray,
            load_kg: float, c: int, cal: Calibration) -> list[dict[str, float]]:
    """Per 30 s window of one corner (200 Hz arrays): the contact share, sigma and the
    relative load error of each reading."""
    fs = accel_sample_rate_hz()
    w = int(WINDOW_S * fs)
    contact = cal.rh_contact_raw[c]
    kg_per_raw = cal.rh_kg_per_raw_q16[c] / 65536.0
    push_per_raw = cal.rh_stop_kg_per_raw_q16[c] / cal.rh_kg_per_raw_q16[c]
    raw_per_n = cal.rh_raw_per_cn_q16[c] / 65536.0 * 100.0
    starts = range(int(SKIP_S * fs), ride_raw.size - w + 1, w)
    sigmas = np.array([np.std(vrel_mps[w0:w0 + w]) for w0 in starts])
    jack_n = jacking_force_n(sigmas, VehicleData()) if sigmas.size else sigmas
    out = []
    for w0, sigma, jack in zip(starts, sigmas, jack_n, strict=True):
        sl = slice(w0, w0 + w)
        r = ride_raw[sl][fresh[sl]].astype(float)
        if r.size == 0:
            continue
        jack_raw = float(jack) * raw_per_n
        eq = r + np.maximum(r - contact, 0.0) * push_per_raw
        means = (r.mean(), r.mean() - jack_raw, eq.mean(), eq.mean() - jack_raw)
        row = {"contact": float(np.mean(r > contact)), "sigma": float(sigma)}
        for name, x in zip(READINGS, means, strict=True):
            row[name] = (cal.ms_design_kg[c] + x * kg_per_raw) / load_kg - 1.0
        out.append(row)
    return out


def _suite_one(spec: Any) -> list[dict[str, float]]:
    view = _plant_view(spec)
    body, _, (ride, fresh) = _counts(view)
    if ride is None:
        return []
    n = body.shape[0]
    cal = load_calibration()
    rows = []
    for c, name in enumerate(CORNERS):
        v = np.asarray(view.truth[f"damper_velocity_{name}_mps"][:n])
        load = (spec.load_front_kg if c < 2 else spec.load_rear_kg) or cal.ms_design_kg[c]
        rows += windows(ride[:, c], fresh[:, c], v, float(load), c, cal)
    return rows


def _second_one(run: dict[str, Any]) -> list[dict[str, float]]:
    _, sig, ecu_in = second_simulator.simulate(run, ride_height=True)
    body, _, (ride, fresh) = _counts(ecu_in)
    n = body.shape[0]
    t_out = np.arange(n) / accel_sample_rate_hz()
    cal = load_calibration()
    rows = []
    for c, name in enumerate(CORNERS):
        travel = sig.travel_m[name]
        v = np.gradient(travel) * second_sim.OUT_RATE_HZ
        v = np.interp(t_out, np.arange(travel.size) / second_sim.OUT_RATE_HZ, v)
        load = run["load_front_kg"] * (1.0 if c < 2 else second_sim.REAR_MS_DESIGN_KG
                                       / second_sim.MS_DESIGN_KG)
        rows += windows(ride[:, c], fresh[:, c], v, load, c, cal)
    return rows


def table(rows: list[dict[str, float]]) -> None:
    """Print the median [5 %, 95 %] load error of each reading per bin."""
    print("  beyond contact  sigma (m/s)  windows  " + "  ".join(f"{r:>24s}" for r in READINGS))
    for lo, hi in CONTACT_BINS:
        for slo, shi in SIGMA_BINS_MPS:
            sel = [r for r in rows if lo <= r["contact"] < hi and slo <= r["sigma"] < shi]
            if not sel:
                continue
            cells = []
            for name in READINGS:
                e = np.array([r[name] for r in sel])
                cells.append(f"{np.median(e):+.3f} [{np.percentile(e, 5):+.3f},"
                             f"{np.percentile(e, 95):+.3f}]")
            print(f"  {lo:5.3f}-{min(hi, 1.0):4.2f}  {slo:4.2f}-{min(shi, 9.0):4.2f}  "
                  f"{len(sel):7d}  " + "  ".join(f"{x:>24s}" for x in cells))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--second-sim", action="store_true",
                    help="also the second simulator's regular and heavy stress grids")
    args = ap.parse_args(argv)
    if args.jobs < 1:
        ap.error("--jobs must be >= 1")
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        print("full suite (project plant, ride heights), load / true load - 1 per 30 s window:")
        table([r for rows in pool.map(_suite_one, suite_runs("full")) for r in rows])
        if args.second_sim:
            for title, grid in (
                    ("second simulator, regular grid",
                     second_simulator.runs(600.0)),
                    ("second simulator, heavy stress grid (fronts 660-700 kg)",
                     second_simulator.runs(600.0, stress=True, heavy=True))):
                print(f"{title}:")
                table([r for rows in pool.map(_second_one, grid) for r in rows])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
