"""Where the health error comes from: the ECU's regression model on the plant's true signals.

    python benchmarks/error_budget.py [--suite full] [--runs full-036,full-016,...] [--lp-hz 8]

For each run of an evaluation suite (re-simulated from its seed) and each axle, the ECU's
per-axle body force balance is fitted by least squares in floating point, with the ECU's
band-pass (second-order Butterworth low-pass, four HP1 stages at 2**-7 per tick) applied to
every term, once on the plant's ground-truth kinematics instead of anything estimated from
the accelerometers:

- `forces`: body acceleration against the true spring, bumpstop and strut (damper + friction
  through the top mount) forces. Every coefficient must come out equal (1 / effective mass):
  a check of the plant and of the axle form, not of the ECU.
- `model`: the ECU's regressors built from the true relative displacement and velocity
  (spring x, nominal damper force F_nom(v), friction sign, the first-order top-mount term
  d2x/dt2, the other axle's spring and damper sums). Its health, Ks_nominal * theta_D /
  theta_X, differs from the truth by the model error alone (plus the spring tolerance,
  which no accelerometer can see: h reads truth / spring_scale).
- `model, true damper velocity`: the same with the damper's own velocity (behind the top
  mount) in F_nom: what a perfect top-mount model would give.
- `model + jerk`: the model plus a second-order top-mount term d3x/dt3 per corner.
- `model + true bumpstop forces`: the model plus the plant's bumpstop force per corner (a
  regressor the ECU cannot form without the corner's static position).

The ECU itself never sees any of this; the figures bound what its model structure can reach.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from scipy import signal

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ecu.calibration_design import VehicleData, nominal_force_n  # noqa: E402
from plant.batch import run_batch  # noqa: E402
from tools.evaluation.campaign import suite_runs  # noqa: E402

FS_HZ = 200.0
T_S = 1.0 / FS_HZ
AXLES = (("fl", "fr", "rl", "rr"), ("rl", "rr", "fl", "fr"))
CORNERS = ("fl", "fr", "rl", "rr")
TAU_S = (5515.0 + 3000.0) / 2.0e6  # (c0 + bush damping) / bush stiffness, nominal
TAU_B_S = 3000.0 / 2.0e6
_BB, _BA = signal.bilinear([TAU_B_S, 1.0], [TAU_S, 1.0], fs=FS_HZ)


def BUSH(f: np.ndarray) -> np.ndarray:
    """The nominal series bush as a lead-lag (1 + tau_b s) / (1 + tau s) on the force."""
    return signal.lfilter(_BB, _BA, f)


DEFAULT_RUNS = "full-036,full-016,full-010,full-073"


def band(x: np.ndarray, lp: tuple[np.ndarray, np.ndarray], bp_shift: int = 7) -> np.ndarray:
    """The ECU's L = LP * HP1**4."""
    y = signal.lfilter(lp[0], lp[1], x)
    p = 1.0 - 2.0 ** -bp_shift
    for _ in range(4):
        y = signal.lfilter([1.0, -1.0], [1.0, -p], y)
    return y


def fit(y: np.ndarray, cols: list[np.ndarray], lp: tuple[np.ndarray, np.ndarray],
        skip: int) -> np.ndarray:
    a = np.column_stack([band(c, lp) for c in cols])[skip:]
    theta, *_ = np.linalg.lstsq(a, band(y, lp)[skip:], rcond=None)
    return theta


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--suite", default="full")
    ap.add_argument("--runs", default=DEFAULT_RUNS, help="comma-separated run ids")
    ap.add_argument("--lp-hz", type=float, default=8.0, help="the band-pass low-pass corner")
    args = ap.parse_args(argv)
    specs = {s.run_id: s for s in suite_runs(args.suite)}
    vd = VehicleData()
    lp = signal.butter(2, args.lp_hz, fs=FS_HZ)
    for rid in args.runs.split(","):
        s = specs[rid]
        t = run_batch([s.scenario()], workers=1)[0].truth
        print(f"{rid}: road {s.road_class}, speed {s.speed_profile}, friction {s.friction_n:g} N, "
              f"top mount {f'x{s.topmount_k_scale:.2f}' if s.topmount else 'off'}, spring x"
              f"{s.spring_scale_front:.3f} / x{s.spring_scale_rear:.3f}, health {s.health}")
        skip = len(t["zs_fl_m"]) // 4
        for ax, (cl, cr, ol, orr) in enumerate(AXLES):
            ks = vd.ks_n_per_m[0 if ax == 0 else 2]
            scale = s.spring_scale_front if ax == 0 else s.spring_scale_rear
            truth = [s.health[CORNERS.index(c)] for c in (cl, cr)]
            y = 0.5 * (t[f"body_accel_{cl}_mps2"] + t[f"body_accel_{cr}_mps2"])

            def force(c: str, name: str, t: dict[str, np.ndarray] = t) -> np.ndarray:
                return t[f"{name}_{c}_n"]

            strut = {c: force(c, "spring_force") + force(c, "bumpstop_force")
                     - force(c, "damper_force") for c in (ol, orr)}
            th = fit(y, [force(cl, "spring_force"), force(cr, "spring_force"),
                         force(cl, "bumpstop_force"), force(cr, "bumpstop_force"),
                         -force(cl, "damper_force"), -force(cr, "damper_force"),
                         strut[ol] + strut[orr]], lp, skip)
            used = [i for i, f in enumerate((force(cl, "spring_force"), force(cr, "spring_force"),
                                             force(cl, "bumpstop_force"),
                                             force(cr, "bumpstop_force"),
                                             force(cl, "damper_force"),
                                             force(cr, "damper_force"))) if np.std(f) > 1e-6]
            spread = (th[used].max() - th[used].min()) / abs(th[used].mean())
            x = {c: t[f"zu_{c}_m"] - t[f"zs_{c}_m"] for c in (cl, cr, ol, orr)}
            v = {c: t[f"vu_{c}_mps"] - t[f"vs_{c}_mps"] for c in x}
            vd_true = {c: -t[f"damper_velocity_{c}_mps"] for c in x}
            acc = {c: np.gradient(v[c], T_S) for c in x}
            jerk = {c: np.gradient(acc[c], T_S) for c in x}
            out = []
            for label, vel, extra in (("model", v, ""), ("model, true damper velocity",
                                                          vd_true, ""),
                                      ("model + jerk", v, "jerk"),
                                      ("model, damper through nominal bush", v, "bush"),
                                      ("model + true bumpstop forces", v, "stop")):
                fn = {c: nominal_force_n(vel[c], vd) for c in x}
                fr = {c: np.tanh(vel[c] / 0.005) for c in x}
                if extra == "bush":
                    fn = {c: BUSH(fn[c]) for c in x}
                    fr = {c: BUSH(fr[c]) for c in x}
                cols = [x[cl], x[cr], fn[cl], fn[cr], fr[cl], fr[cr], acc[cl], acc[cr],
                        x[ol] + x[orr], fn[ol] + fn[orr]]
                if extra == "jerk":
                    cols += [jerk[cl], jerk[cr]]
                elif extra == "stop" and np.std(force(cl, "bumpstop_force")) > 1e-6:
                    cols += [force(cl, "bumpstop_force") / ks, force(cr, "bumpstop_force") / ks]
                th = fit(y, cols, lp, skip)
                h = (ks * th[2] / th[0], ks * th[3] / th[1])
                err = [h[i] - truth[i] / scale for i in range(2)]
                out.append(f"{label}: h {h[0]:.3f} {h[1]:.3f} (error beyond the spring "
                           f"tolerance {err[0]:+.3f} {err[1]:+.3f})")
            print(f"  axle {ax}: forces fit with equal coefficients within {spread:.1e}")
            for line in out:
                print(f"    {line}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
