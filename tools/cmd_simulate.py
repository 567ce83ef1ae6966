"""`shockbench simulate`: run the plant as fast as it can and write accelerometer CSV."""

from __future__ import annotations

import argparse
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
                   help="mems (default: noise, bias, range, anti-alias) or ideal (validation)")
    p.add_argument("--load-kg", metavar="KG",
                   help="sprung mass per corner: '600', 'F=600,R=500' or 'FL=610,...'")
    p.add_argument("--friction-n", type=float, default=50.0,
                   help="strut Coulomb friction, N (default 50)")
    p.add_argument("--no-topmount", action="store_true", help="rigid top mount")


def add_subparser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "simulate", help="simulate the suspension and write accelerometer CSV",
        description="Simulate a car on an ISO 8608 road; write 200 Hz accelerometer readings "
                    "(m/s^2, as the sensors report them) to CSV.")
    add_scenario_arguments(p)
    p.add_argument("--csv", required=True, metavar="OUT.csv", help="accelerometer CSV")
    p.add_argument("--truth", metavar="TRUTH.csv", help="ground-truth CSV (+ .json sidecar)")
    p.add_argument("--log", metavar="OUT.log", help="also write the CAN frames as a log")
    p.set_defaults(run=run)
    return p


def scenario_from_args(args: argparse.Namespace):  # -> plant.scenario.Scenario
    from plant.scenario import CORNERS, Scenario, parse_health, parse_load

    try:
        if args.corners.strip().lower() == "all":
            corners = CORNERS
        else:
            corners = tuple(c.strip() for c in args.corners.split(",") if c.strip())
        health = parse_health(args.health) if args.health else dict.fromkeys(CORNERS, 1.0)
        load = parse_load(args.load_kg) if args.load_kg else None
        return Scenario(
            road_class=args.road, speed_kph=args.speed_kph, duration_s=args.duration_s,
            seed=args.seed, model=args.model, corners=corners, health=health,  # type: ignore[arg-type]
            damper_table=args.damper_table, damper_linear_ns_per_m=args.damper_linear,
            bumpstop=not args.no_bumpstop, sensor=args.sensor, load_kg=load,  # type: ignore[arg-type]
            friction_n=args.friction_n, topmount=not args.no_topmount,
            speed_profile=args.speed_profile)
    except ValueError as err:
        raise CliError(str(err)) from err


def run(args: argparse.Namespace) -> int:
    from plant import csvio, sim

    scenario = scenario_from_args(args)
    t0 = time.perf_counter()
    try:
        result = sim.run(scenario)
    except ValueError as err:
        raise CliError(str(err)) from err
    wall = time.perf_counter() - t0
    try:
        csvio.write_sensor_csv(result, args.csv)
        if args.truth:
            csvio.write_truth_csv(result, args.truth)
        if args.log:
            from plant import frames

            frames.write_log(result, args.log)
    except OSError as err:
        raise CliError(f"cannot write output: {err}") from err
    print(f"simulated {scenario.duration_s:g} s ({scenario.model}, {len(result.corners)} "
          f"corners) in {wall:.2f} s -> {args.csv}", file=sys.stderr)
    return 0
