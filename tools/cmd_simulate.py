"""`shockbench simulate`: run the plant as fast as it can and write accelerometer CSV."""

from __future__ import annotations

import argparse
import math
import sys
import time

from tools.cli import CliError


def add_scenario_arguments(p: argparse.ArgumentParser) -> None:
    """The scenario options (shared with `shockbench plant` and `bench`)."""
    p.add_argument("--road", default="B", metavar="CLASS",
                   help="ISO 8608 road class A-H, or 'flat' (default %(default)s)")
    p.add_argument("--speed-kph", type=float, default=60.0,
                   help="constant speed (default %(default)s)")
    p.add_argument("--speed-profile", metavar="TEXT",
                   help="'80', 'ramp:30:130:300' or 'stopgo:40:60:10' (overrides --speed-kph)")
    p.add_argument("--duration-s", type=float, default=10.0,
                   help="simulated time (default %(default)s)")
    p.add_argument("--health", default="", metavar="FL=0.7,RR=0.8",
                   help="damper health factors in [0.2, 1.2], others 1.0 (default '%(default)s')")
    p.add_argument("--damper-table", default="nominal",
                   choices=("nominal", "degraded20", "degraded30"),
                   help="base damper curve (thesis Tables 3.2-3.4), scaled by health")
    p.add_argument("--seed", type=int, default=0, help="road and sensor seed (default 0)")
    p.add_argument("--model", default="full", help="full (default) or quarter")
    p.add_argument("--corners", default="all", help="fl, fr, rl, rr, a comma list, or all")
    p.add_argument("--damper-linear", type=float, metavar="C",
                   help="linear damper of C Ns/m instead of the tables (validation)")
    p.add_argument("--no-bumpstop", action="store_true", help="no bumpstop (validation)")
    p.add_argument("--sensor", default="mems",
                   help="mems (default: noise, bias, scale error, range, anti-alias), "
                        "mems-trimmed (the same parts with their sensitivity trimmed: no scale "
                        "error) or ideal (validation)")
    p.add_argument("--load-kg", metavar="KG",
                   help="sprung mass per corner: '600', 'F=600,R=500' or 'FL=610,...'")
    p.add_argument("--friction-n", type=float, default=50.0,
                   help="strut Coulomb friction, N (default 50)")
    p.add_argument("--no-topmount", action="store_true", help="rigid top mount")
    p.add_argument("--no-ride-height", action="store_true",
                   help="no ride-height sensors (no RIDE_HEIGHT frames)")
    p.add_argument("--tyre-scale", type=float, default=1.0, metavar="F",
                   help="tyre vertical stiffness factor, both axles (default 1 = 160 N/mm)")
    p.add_argument("--spring-scale", default="", metavar="F|F=F,R=F",
                   help="spring rate factor (tolerance): '1.03' (both axles) or "
                        "'F=1.02,R=0.97' (default 1: 28 N/mm front, 26 N/mm rear)")
    tm = p.add_mutually_exclusive_group()
    tm.add_argument("--topmount-scale", type=float, metavar="F",
                    help="top-mount stiffness factor (default 1 = 2000 N/mm)")
    tm.add_argument("--topmount-n-per-mm", type=float, metavar="K",
                    help="top-mount stiffness, N/mm (default 2000)")
    p.add_argument("--pothole", action="append", metavar="X_M:DEPTH_M:LENGTH_M[:SIDE]",
                   help="a pothole centred at track position X_M (rear axle starts at 0, "
                        "front at the wheelbase), SIDE left/right/both (default both); "
                        "repeatable")
    p.add_argument("--bump", action="append", metavar="X_M:HEIGHT_M:LENGTH_M",
                   help="a speed bump across both tracks at X_M; repeatable")


def add_output_error_arguments(p: argparse.ArgumentParser) -> None:
    """Start offset and extra sensor errors applied to the bus counts after the run
    (plant.output_errors; what the evaluation campaign gives the ECU)."""
    p.add_argument("--skip-s", type=float, default=0.0, metavar="S",
                   help="drop the first S seconds of output, a log that starts while driving "
                        "(--duration-s includes them; default 0)")
    p.add_argument("--extra-noise-counts", type=float, default=0.0, metavar="STD",
                   help="extra white noise on every sensor, std in counts of 1/2048 g "
                        "(default 0)")
    p.add_argument("--extra-bias-counts", type=float, default=0.0, metavar="B",
                   help="extra fixed offset per sensor, drawn in +-B counts (default 0)")
    p.add_argument("--range-g", type=float, default=16.0, metavar="G",
                   help="sensor full scale: counts clip at +-G*2048 (default 16)")


def add_subparser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "simulate", help="simulate the suspension and write accelerometer CSV",
        description="Simulate a car on an ISO 8608 road; write 200 Hz accelerometer readings "
                    "(m/s^2, as the sensors report them) to CSV.")
    add_scenario_arguments(p)
    add_output_error_arguments(p)
    p.add_argument("--csv", metavar="OUT.csv", help="accelerometer CSV")
    p.add_argument("--truth", metavar="TRUTH.csv", help="ground-truth CSV (+ .json sidecar)")
    p.add_argument("--log", metavar="OUT.log", help="also write the CAN frames as a log")
    p.set_defaults(run=run)
    return p


def _parse_axle_scale(text: str, what: str) -> tuple[float, float]:
    """'1.03' -> (1.03, 1.03); 'F=1.02,R=0.97' -> (1.02, 0.97) (an axle not named: 1)."""
    out = {"f": 1.0, "r": 1.0}
    if "=" not in text:
        out = dict.fromkeys(out, _number(text, what))
    else:
        for item in (i.strip() for i in text.split(",")):
            name, _, value = item.partition("=")
            if name.strip().lower() not in out:
                raise ValueError(f"bad {what} item {item!r}: expected F=VALUE or R=VALUE")
            out[name.strip().lower()] = _number(value, what)
    return _check_scale(out["f"], what), _check_scale(out["r"], what)


def _number(text: str, what: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"bad {what} value {text!r}: expected a number") from None


def _check_scale(value: float, what: str) -> float:
    if not (math.isfinite(value) and 0.1 <= value <= 10.0):
        raise ValueError(f"{what} must be in [0.1, 10], got {value:g}")
    return value


def _parse_event(kind: str, text: str):  # -> plant.scenario.RoadEvent
    from plant.scenario import RoadEvent

    parts = text.split(":")
    n_max = 4 if kind == "pothole" else 3
    form = "X_M:DEPTH_M:LENGTH_M[:SIDE]" if kind == "pothole" else "X_M:HEIGHT_M:LENGTH_M"
    if not 3 <= len(parts) <= n_max:
        raise ValueError(f"bad --{kind} {text!r}: expected {form}")
    try:
        x_m, size_m, length_m = (float(v) for v in parts[:3])
    except ValueError:
        raise ValueError(f"bad --{kind} {text!r}: expected numbers in {form}") from None
    side = parts[3].strip().lower() if len(parts) == 4 else "both"
    return RoadEvent(kind, x_m, size_m, length_m, side)


def scenario_from_args(args: argparse.Namespace):  # -> plant.scenario.Scenario
    from dataclasses import replace

    from plant.params import FRONT_CORNER, REAR_CORNER, TopMountParams
    from plant.scenario import CORNERS, Scenario, parse_health, parse_load

    try:
        if args.corners.strip().lower() == "all":
            corners = CORNERS
        else:
            corners = tuple(c.strip() for c in args.corners.split(",") if c.strip())
        health = parse_health(args.health) if args.health else dict.fromkeys(CORNERS, 1.0)
        load = parse_load(args.load_kg) if args.load_kg else None
        tyre = _check_scale(args.tyre_scale, "tyre scale")
        spring_f, spring_r = (_parse_axle_scale(args.spring_scale, "spring scale")
                              if args.spring_scale else (1.0, 1.0))
        # Same arithmetic as tools.evaluation.campaign.RunSpec.scenario (exact reproduction).
        front = replace(FRONT_CORNER, ks_n_per_m=FRONT_CORNER.ks_n_per_m * spring_f,
                        kt_n_per_m=FRONT_CORNER.kt_n_per_m * tyre)
        rear = replace(REAR_CORNER, ks_n_per_m=REAR_CORNER.ks_n_per_m * spring_r,
                       kt_n_per_m=REAR_CORNER.kt_n_per_m * tyre)
        tm = TopMountParams()
        if args.topmount_n_per_mm is not None:
            k = args.topmount_n_per_mm
            if not (math.isfinite(k) and 10.0 <= k <= 1e6):
                raise ValueError(f"top-mount stiffness must be in [10, 1e6] N/mm, got {k:g}")
            tm = replace(tm, k_n_per_m=k * 1000.0)
        elif args.topmount_scale is not None:
            tm = replace(tm, k_n_per_m=tm.k_n_per_m * _check_scale(args.topmount_scale,
                                                                   "top-mount scale"))
        events = tuple([_parse_event("pothole", t) for t in args.pothole or ()]
                       + [_parse_event("bump", t) for t in args.bump or ()])
        return Scenario(
            road_class=args.road, speed_kph=args.speed_kph, duration_s=args.duration_s,
            seed=args.seed, model=args.model, corners=corners, health=health,  # type: ignore[arg-type]
            damper_table=args.damper_table, damper_linear_ns_per_m=args.damper_linear,
            bumpstop=not args.no_bumpstop, sensor=args.sensor, load_kg=load,  # type: ignore[arg-type]
            friction_n=args.friction_n, topmount=not args.no_topmount,
            ride_height_sensors=not args.no_ride_height,
            speed_profile=args.speed_profile, events=events, front=front, rear=rear,
            topmount_params=tm)
    except ValueError as err:
        raise CliError(str(err)) from err


def output_errors_from_args(args: argparse.Namespace, seed: int):
    """-> plant.output_errors.OutputErrors (the scenario seed seeds the extra errors)."""
    from plant.output_errors import OutputErrors

    try:
        return OutputErrors(skip_s=args.skip_s, noise_counts=args.extra_noise_counts,
                            bias_counts=args.extra_bias_counts, range_g=args.range_g, seed=seed)
    except ValueError as err:
        raise CliError(str(err)) from err


def run(args: argparse.Namespace) -> int:
    from plant import csvio, sim
    from plant.output_errors import apply_output_errors

    if not (args.csv or args.log):
        raise CliError("nothing to write: give --csv OUT.csv and/or --log OUT.log")
    scenario = scenario_from_args(args)
    errors = output_errors_from_args(args, scenario.seed)
    if errors.skip_s >= scenario.duration_s:
        raise CliError(f"--skip-s {errors.skip_s:g} must be shorter than --duration-s "
                       f"{scenario.duration_s:g}")
    t0 = time.perf_counter()
    try:
        result = apply_output_errors(sim.run(scenario), errors)
    except ValueError as err:
        raise CliError(str(err)) from err
    wall = time.perf_counter() - t0
    try:
        if args.csv:
            csvio.write_sensor_csv(result, args.csv)
        if args.truth:
            csvio.write_truth_csv(result, args.truth)
        if args.log:
            from plant import frames

            frames.write_log(result, args.log)
    except (OSError, ValueError) as err:  # ValueError: python-can knows no such log suffix
        raise CliError(f"cannot write output: {err}") from err
    print(f"simulated {scenario.duration_s:g} s ({scenario.model}, {len(result.corners)} "
          f"corners) in {wall:.2f} s -> {args.csv or args.log}", file=sys.stderr)
    return 0
