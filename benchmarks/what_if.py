"""Upper bounds: the evaluation targets if the ECU knew what no accelerometer tells it.

    python benchmarks/what_if.py [--suite full] [--jobs 2] [--variants calibrated,true-load,...]

Runs an evaluation suite (the same runs, seeds and batch ECU as `shockbench eval`) once per
variant and prints the report's targets for each:

- `calibrated`: the ECU as shipped (the figures of docs/results.md: the cars have
  ride-height sensors).
- `no-ride-height`: the same runs without ride-height sensors (accelerometers only; the
  figures of docs/results-accelerometers-only.md). The variants below are also without.
- `true-load`: each run's calibration gets the run's true sprung loads as its load floor and
  WORN references (`ms_floor_kg`, `ms_worn_ref_kg`, `ms_worn_ref_stiff_kg`), so the
  stiffened-spring rescaling uses the true load instead of the worst plausible one: what a
  ride-height input (for example a headlamp-levelling sensor) could be worth. An oracle
  for this script only; the ECU never sees the plant.
- `true-load-any`: the same, and the plausible load range opened (no NO_VERDICT_LOAD).
- `no-extra-noise`: the runs without the campaign's extra accelerometer noise (the MEMS
  model's own noise stays): what removing the noise bias of the displacement regressor
  could be worth at most.

The ones below keep the ride-height sensors (compare them with `calibrated`) and change
the car, not the ECU:

- `trimmed-sensors`: every accelerometer's sensitivity trimmed (plant sensor
  `mems-trimmed`: scale error 0 instead of +-2 %, bias and noise as drawn). A body and a
  wheel sensor whose sensitivities differ by d read the relative acceleration as
  (1 + e_wheel) a_rel + d a_body, so a share of the body's own motion enters the
  displacement regressor: what an end-of-line sensitivity trim would be worth.
- `no-friction`: the runs without strut friction (`friction_n` = 0).
- `trimmed-no-friction`: both.
- `ride-no-extra-noise`: `no-extra-noise` with the ride-height sensors kept.
- `nominal-springs`: every spring at its nominal rate (spring scale 1.0 instead of the
  drawn +-5 %): what the spring tolerance, which no sensor of the car sees, costs.
- `no-stop-damping`: the jounce bumper without its contact damping (500 Ns/m, about 0.09
  of the damper's c0). A corner resting on its stop is always in contact, so the body
  balance reads the stop's damping as damper damping: what that costs the corners on
  their stops. (It also changes how often a rough road reaches the stop.)
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tools.evaluation import metrics, report  # noqa: E402
from tools.evaluation.campaign import RunSpec, run_one, suite_runs  # noqa: E402
from tools.evaluation.ecurun import load_calibration  # noqa: E402

_CAR_CHANGES: dict[str, dict[str, Any]] = {
    "trimmed-sensors": {"sensor": "mems-trimmed"},
    "no-friction": {"friction_n": 0.0},
    "trimmed-no-friction": {"sensor": "mems-trimmed", "friction_n": 0.0},
    "ride-no-extra-noise": {"extra_noise_counts": 0.0},
    "nominal-springs": {"spring_scale_front": 1.0, "spring_scale_rear": 1.0},
}
VARIANTS = ("calibrated", "no-ride-height", "true-load", "true-load-any", "no-extra-noise",
            *_CAR_CHANGES, "no-stop-damping")


@dataclasses.dataclass(frozen=True)
class _NoStopDamping(RunSpec):
    """A run whose jounce bumpers have no contact damping (everything else as drawn)."""

    def scenario(self) -> Any:
        sc = super().scenario()
        front, rear = (dataclasses.replace(c, bumpstop=dataclasses.replace(
            c.bumpstop, contact_damping_ns_per_m=0.0)) for c in (sc.front, sc.rear))
        return dataclasses.replace(sc, front=front, rear=rear)


def no_stop_damping(spec: RunSpec) -> RunSpec:
    """`spec` with jounce bumpers without their contact damping."""
    return _NoStopDamping(**{f.name: getattr(spec, f.name) for f in dataclasses.fields(spec)})


def _one(args: tuple[RunSpec, str, str, Any]) -> dict[str, Any]:
    spec, suite, variant, cal = args
    if variant == "no-stop-damping":
        return run_one(no_stop_damping(spec), suite, calibration=cal)
    if variant in _CAR_CHANGES:
        return run_one(dataclasses.replace(spec, **_CAR_CHANGES[variant]), suite,
                       calibration=cal)
    if variant != "calibrated":
        spec = dataclasses.replace(spec, ride_height=False)
    if variant == "no-extra-noise":
        spec = dataclasses.replace(spec, extra_noise_counts=0.0)
    elif variant.startswith("true-load"):
        lf = int(round(spec.load_front_kg or cal.ms_design_kg[0]))
        lr = int(round(spec.load_rear_kg or cal.ms_design_kg[2]))
        change: dict[str, Any] = {"ms_floor_kg": (lf, lf, lr, lr),
                                  "ms_worn_ref_kg": (lf, lf, lr, lr),
                                  "ms_worn_ref_stiff_kg": (lf, lf, lr, lr)}
        if variant == "true-load-any":
            change.update(ms_min_kg=(1, 1, 1, 1), ms_stiff_min_kg=(1, 1, 1, 1),
                          ms_max_kg=(30000,) * 4)
        cal = dataclasses.replace(cal, **change)
    return run_one(spec, suite, calibration=cal)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--suite", default="full", choices=("quick", "full"))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--variants", default=",".join(VARIANTS))
    args = ap.parse_args(argv)
    variants = args.variants.split(",")
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown or args.jobs < 1:
        print(f"unknown variant(s) {', '.join(unknown)}; choose from {', '.join(VARIANTS)}"
              if unknown else "--jobs must be >= 1", file=sys.stderr)
        return 2
    specs = suite_runs(args.suite)
    cal = load_calibration()
    lo, hi = metrics.ECU_LOAD_ENVELOPE_KG
    print(f"{args.suite} suite, {len(specs)} runs; detection = h <= 0.75, classes A-D, "
          f"<= 10 km; envelope = front-equivalent load {lo:g}-{hi:g} kg")
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        for v in variants:
            results = list(pool.map(_one, [(s, args.suite, v, cal) for s in specs]))
            rep = report.build(results, {"suite": args.suite, "command": "what_if",
                                         "date": "-"})
            t = rep["targets"]
            env = next(iter(rep["detection_by_load_envelope"].values()))
            d = rep["detection_target"]
            print(f"  {v:19s} false DTCs {t['zero_false_service']['value']}, detection "
                  f"{d['detected']}/{d['corners']} = {d['probability']}, in the envelope "
                  f"{env['detected']}/{env['corners']} = {env['probability']}, median "
                  f"{d['distance_p50_km']} km, valid-error p95 {t['valid_error_p95']['value']}")
            by_stop = rep["error_by_stop_clearance"]
            print("    p95 by static clearance to the bumpstop: " + ", ".join(
                f"{g} {b['samples_p95']}" for g, b in by_stop.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
