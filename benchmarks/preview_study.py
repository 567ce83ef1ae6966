"""Float study: damper health from the wheel-side balance with road preview (not in the ECU).

The rear wheel of a track runs over the road the front wheel met tau = wheelbase / V
earlier, so the unknown road cancels between the two wheel balances
``zu + (mu a_w + F_strut) / Kt``, front at t and rear at t + tau. With the strut force
``Ks x + h F_nom(v) + F_f tanh(v / 5 mm/s)`` plus the anti-roll bar, the unknowns 1/Kt,
h/Kt, F_f/Kt and K_arb/Kt enter linearly: h comes out in absolute terms, without the
sprung mass, so the load (and the light/heavy ambiguity of the body-side estimator)
does not appear. Inputs: the int16 accelerometer counts and the speed only; the plant's
truth is used for the comparison. Usage:
python benchmarks/preview_study.py [--road C] [--kph 54] [--band-hz 3 20] [--bush] [--seconds 120]
python benchmarks/preview_study.py --suite full [--jobs 2]   (every corner of the campaign)
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np
from scipy import signal

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from dbc import ACCEL_LSB_MPS2  # noqa: E402
from ecu.calibration_design import VehicleData, linear_slope_ns_per_m, nominal_force_n  # noqa: E402
from plant.params import FRONT_CORNER, REAR_CORNER, VehicleParams  # noqa: E402
from plant.scenario import Scenario  # noqa: E402
from plant.sim import run  # noqa: E402
from tools.evaluation.campaign import RunSpec, ecu_view, suite_runs  # noqa: E402

FS_HZ = 200.0
MU_KG = np.array([FRONT_CORNER.mus_kg] * 2 + [REAR_CORNER.mus_kg] * 2)
KS_N_PER_M = np.array([FRONT_CORNER.ks_n_per_m] * 2 + [REAR_CORNER.ks_n_per_m] * 2)
WHEELBASE_M = VehicleParams().wheelbase_m
_VD = VehicleData()  # the ECU's nominal part data (damper table, bush)
HP_HZ = 0.05
# first-order sections (bilinear): HP1 = s / (s + w), LI = 1 / (s + w) (a leaky integrator)
_HP1 = signal.bilinear([1.0, 0.0], [1.0, 2 * np.pi * HP_HZ], FS_HZ)
_LI = signal.bilinear([0.0, 1.0], [1.0, 2 * np.pi * HP_HZ], FS_HZ)
C0_NS_PER_M = _VD.rebound_n[0] / _VD.velocity_mps[0]  # rebound slope of the first point


def _bush_lead_lag() -> tuple[np.ndarray, np.ndarray]:
    """The ECU's nominal top-mount bush in series with the damper, (1 + tau_b s) / (1 + tau s)
    (ecu/calibration_design.py, bush_q30), in float."""
    k = _VD.topmount_k_n_per_m
    assert k is not None
    tau_b = _VD.topmount_c_ns_per_m / k
    tau = (linear_slope_ns_per_m(_VD) + _VD.topmount_c_ns_per_m) / k
    return signal.bilinear([tau_b, 1.0], [tau, 1.0], fs=FS_HZ)


def _chain(x: np.ndarray, n_hp: int, n_li: int) -> np.ndarray:
    for _ in range(n_hp):
        x = signal.lfilter(*_HP1, x)
    for _ in range(n_li):
        x = signal.lfilter(*_LI, x)
    return x


def estimate(body_counts: np.ndarray, wheel_counts: np.ndarray, speed_kph: np.ndarray,
             band_hz: tuple[float, float] = (3.0, 20.0), bush: bool = False,
             skip_s: float = 30.0) -> list[dict[str, float]]:
    """Per track (left, right): Kt (N/mm), h front, h rear, R^2 of the preview balance.

    Every term passes the same P = HP1^4 (then the band-pass): displacements are
    HP1^2 LI^2 of the accelerations, velocities HP1^3 LI, accelerations HP1^4, and the
    damper force splits into its linear part (exact, from P v) and the remainder of the
    table, evaluated on the estimated velocity (as the ECU's body-side regressors)."""
    b = body_counts * ACCEL_LSB_MPS2
    w = wheel_counts * ACCEL_LSB_MPS2
    t = np.arange(len(b)) / FS_HZ
    dist_m = np.cumsum(speed_kph / 3.6) / FS_HZ
    t_rear = np.interp(dist_m + WHEELBASE_M, dist_m, t)  # rear reaches today's front road

    band = signal.butter(2, band_hz, "band", fs=FS_HZ, output="sos")

    def bp(x: np.ndarray) -> np.ndarray:
        return signal.sosfilt(band, x)

    def later(x: np.ndarray) -> np.ndarray:
        return np.interp(t_rear, t, x)

    a_rel = w - b
    a_w = np.stack([_chain(w[:, c], 4, 0) for c in range(4)], 1)
    v = np.stack([_chain(a_rel[:, c], 3, 1) for c in range(4)], 1)
    x = np.stack([_chain(a_rel[:, c], 2, 2) for c in range(4)], 1)
    zu = np.stack([_chain(w[:, c], 2, 2) for c in range(4)], 1)
    rem = nominal_force_n(v, _VD) - C0_NS_PER_M * v
    damper = C0_NS_PER_M * v + np.stack([_chain(rem[:, c], 4, 0) for c in range(4)], 1)
    fric = np.stack([_chain(np.tanh(v[:, c] / 0.005), 4, 0) for c in range(4)], 1)
    if bush:
        lead_lag = _bush_lead_lag()
        damper = np.stack([signal.lfilter(*lead_lag, damper[:, c]) for c in range(4)], 1)
        fric = np.stack([signal.lfilter(*lead_lag, fric[:, c]) for c in range(4)], 1)
    known = MU_KG * a_w + KS_N_PER_M * x  # wheel inertia + spring force (N)
    keep = (speed_kph > 20.0) & (t > skip_s) & (t_rear < t[-1] - 1.0)
    out = []
    for side in (0, 1):
        f, r = side, 2 + side
        sign = 1.0 if side == 0 else -1.0
        cols = [bp(known[:, f]) - later(bp(known[:, r])),
                bp(damper[:, f]), -later(bp(damper[:, r])),
                bp(fric[:, f]), -later(bp(fric[:, r])),
                sign * bp(x[:, 0] - x[:, 1]), -sign * later(bp(x[:, 2] - x[:, 3]))]
        y = later(bp(zu[:, r])) - bp(zu[:, f])
        a = np.stack([c[keep] for c in cols], 1)
        th = np.linalg.lstsq(a, y[keep], rcond=None)[0]
        r2 = 1.0 - np.var(y[keep] - a @ th) / np.var(y[keep])
        out.append({"kt_n_per_mm": 1.0 / th[0] / 1e3, "h_front": th[1] / th[0],
                    "h_rear": th[2] / th[0], "r2": r2})
    return out


CASES: dict[str, dict[str, object]] = {
    "ideal: no friction, rigid mount": dict(friction_n=0.0, topmount=False),
    "+ 80 N friction": dict(friction_n=80.0, topmount=False),
    "+ top mount": dict(friction_n=0.0, topmount=True),
    "light 500/420 kg, rigid": dict(friction_n=0.0, topmount=False,
                                    load_kg=(500.0, 500.0, 420.0, 420.0)),
    "heavy 640/540 kg, rigid": dict(friction_n=0.0, topmount=False,
                                    load_kg=(640.0, 640.0, 540.0, 540.0)),
    "springs +5 % (ECU: nominal)": dict(
        friction_n=0.0, topmount=False,
        front=dataclasses.replace(FRONT_CORNER, ks_n_per_m=FRONT_CORNER.ks_n_per_m * 1.05),
        rear=dataclasses.replace(REAR_CORNER, ks_n_per_m=REAR_CORNER.ks_n_per_m * 1.05)),
    "all: top mount, 80 N, 640/540 kg, ramp 40-100 km/h": dict(
        friction_n=80.0, topmount=True, load_kg=(640.0, 640.0, 540.0, 540.0),
        speed_profile="ramp:40:100:120"),
}


def _suite_run(spec: RunSpec) -> tuple[RunSpec, list[float]]:
    """One campaign run (the ECU's view: start offset, extra sensor errors, range): the
    preview estimate (bush term on) of each corner, FL FR RL RR."""
    view = ecu_view(spec, run(spec.scenario()))
    body = np.stack([view.body_raw[c] for c in view.corners], 1).astype(float)
    wheel = np.stack([view.wheel_raw[c] for c in view.corners], 1).astype(float)
    try:
        left, right = estimate(body, wheel, np.asarray(view.speed_kph, float), bush=True)
        h = [left["h_front"], right["h_front"], left["h_rear"], right["h_rear"]]
    except ValueError:  # too little driving above 20 km/h
        h = [float("nan")] * 4
    return spec, h


def suite_errors(suite: str, jobs: int) -> None:
    """|h_preview - h| of every corner of a campaign suite, by road class and by factor."""
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(jobs) as pool:
        results = list(pool.map(_suite_run, suite_runs(suite)))
    rows = []
    for spec, h in results:
        for h_est, h_true in zip(h, spec.health, strict=True):
            if np.isfinite(h_est):
                rows.append((spec, abs(h_est - h_true)))
    groups: dict[str, list[float]] = {}
    for spec, err in rows:
        keys = ["all", f"class {spec.road_class}", f"model {spec.model}",
                f"range {spec.range_g:g} g",
                "extra noise > 3 counts" if spec.extra_noise_counts > 3 else "extra noise <= 3",
                "friction > 100 N" if spec.friction_n > 100 else "friction <= 100 N",
                "rigid mount" if not spec.topmount else (
                    "bush k x >= 1.2" if spec.topmount_k_scale >= 1.2 else "bush k x < 1.2")]
        for k in keys:
            groups.setdefault(k, []).append(err)
    print(f"suite {suite}: {len(results)} runs, {len(rows)} corners with an estimate")
    print("| group | corners | p50 | p95 |")
    print("|---|---:|---:|---:|")
    for k in sorted(groups):
        e = np.array(groups[k])
        print(f"| {k} | {e.size} | {np.percentile(e, 50):.3f} | {np.percentile(e, 95):.3f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=120.0)
    parser.add_argument("--road", default="C")
    parser.add_argument("--kph", type=float, default=54.0)
    parser.add_argument("--band-hz", type=float, nargs=2, default=(3.0, 20.0),
                        metavar=("LO", "HI"), help="band-pass of every term (default 3 20)")
    parser.add_argument("--bush", action="store_true",
                        help="pass damper and friction terms through the ECU's nominal bush")
    parser.add_argument("--suite", choices=("quick", "full"), default=None,
                        help="instead of the cases: every corner of a campaign suite")
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    if args.suite:
        suite_errors(args.suite, args.jobs)
        return
    band = (float(args.band_hz[0]), float(args.band_hz[1]))
    health = (0.7, 1.0, 0.9, 0.6)
    print(f"class {args.road}, {args.kph:g} km/h, {args.seconds:g} s, MEMS sensors, "
          f"true h FL FR RL RR = {health}, Kt {FRONT_CORNER.kt_n_per_m / 1e3:g} N/mm, "
          f"band {band[0]:g}-{band[1]:g} Hz, bush term {'on' if args.bush else 'off'}")
    print("| case | Kt L/R (N/mm) | h FL | h FR | h RL | h RR | R^2 L/R |")
    print("|---|---|---|---|---|---|---|")
    for name, kw in CASES.items():
        sc = Scenario(road_class=args.road, speed_kph=args.kph, duration_s=args.seconds,
                      sensor="mems", health=health, seed=3, **kw)  # type: ignore[arg-type]
        r = run(sc)
        body = np.stack([r.body_raw[c] for c in r.corners], 1).astype(float)
        wheel = np.stack([r.wheel_raw[c] for c in r.corners], 1).astype(float)
        left, right = estimate(body, wheel, np.asarray(r.speed_kph, float), band, args.bush)
        print(f"| {name} | {left['kt_n_per_mm']:.0f} / {right['kt_n_per_mm']:.0f} | "
              f"{left['h_front']:.3f} | {right['h_front']:.3f} | {left['h_rear']:.3f} | "
              f"{right['h_rear']:.3f} | {left['r2']:.3f} / {right['r2']:.3f} |")


if __name__ == "__main__":
    main()
