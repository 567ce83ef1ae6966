"""The run grid: Monte Carlo scenarios (plus the nasty cases), run plant + ECU per run.

A `RunSpec` is one run, drawn deterministically from (suite seed, run index), so a run
repeats bit for bit whatever the number of jobs or the order they finish in. `run_one(spec)`
simulates it (plant batch API), feeds the ECU (`ecurun.run_ecu`, the live node's inputs),
and returns the JSON-able `RunResult` (metrics and thesis indicators; the big arrays stay
in the worker). `run_campaign` spreads runs over processes with a tqdm progress bar.
"""

from __future__ import annotations

import os
import shlex
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from dbc import CORNERS
from plant.output_errors import apply_output_errors
from plant.output_errors import perturb_counts as perturb_counts  # re-export
from plant.params import FRONT_CORNER, REAR_CORNER

SUITES = ("quick", "full")
SUITE_SEED = {"quick": 8608, "full": 1990}
HEALTH_LEVELS = (1.0, 0.95, 0.9, 0.85, 0.8, 0.75, 0.7, 0.6, 0.5)
HEALTHY_LEVELS = (1.0, 0.95, 0.9)
ROAD_CLASSES = ("A", "B", "C", "D", "E")
REAR_LOAD_SCALE = REAR_CORNER.ms_kg / FRONT_CORNER.ms_kg  # rear loads relative to design


@dataclass(frozen=True)
class RunSpec:
    """One run of the campaign. Defaults are the plant's own."""

    run_id: str
    seed: int
    road_class: str
    speed_profile: str  # plant.speed.parse_speed_profile text
    duration_s: float  # what the ECU sees (after start_offset_s)
    health: tuple[float, float, float, float]  # FL FR RL RR
    tag: str = "mc"  # "mc" or the nasty case's name
    model: str = "full"
    load_front_kg: float | None = None  # sprung mass per front corner; None = design
    load_rear_kg: float | None = None
    tyre_scale: float = 1.0  # Kt factor (both axles)
    spring_scale_front: float = 1.0  # Ks factors (tolerance per axle)
    spring_scale_rear: float = 1.0
    friction_n: float = 50.0
    topmount: bool = True
    topmount_k_scale: float = 1.0
    sensor: str = "mems"
    extra_noise_counts: float = 0.0  # added white noise (std, counts) on every sensor
    extra_bias_counts: float = 0.0  # each sensor gets an offset drawn in +-this
    range_g: float = 16.0  # sensor full scale: counts clip at +-range_g * 2048
    start_offset_s: float = 0.0  # the log starts this long into the drive
    potholes: tuple[tuple[float, float, float], ...] = ()  # (x_m, depth_m, length_m)
    ride_height: bool = True  # the car has ride-height sensors (RIDE_HEIGHT frames)

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["health"] = dict(zip(CORNERS, self.health, strict=True))
        d["potholes"] = [list(p) for p in self.potholes]
        return d

    def scenario(self) -> Any:
        """The plant.scenario.Scenario that simulates this run (offset included)."""
        from plant.params import FRONT_CORNER, REAR_CORNER, TopMountParams
        from plant.scenario import RoadEvent, Scenario

        front = replace(FRONT_CORNER, ks_n_per_m=FRONT_CORNER.ks_n_per_m * self.spring_scale_front,
                        kt_n_per_m=FRONT_CORNER.kt_n_per_m * self.tyre_scale)
        rear = replace(REAR_CORNER, ks_n_per_m=REAR_CORNER.ks_n_per_m * self.spring_scale_rear,
                       kt_n_per_m=REAR_CORNER.kt_n_per_m * self.tyre_scale)
        tm = TopMountParams()
        load = None
        if self.load_front_kg is not None or self.load_rear_kg is not None:
            lf = self.load_front_kg or FRONT_CORNER.ms_kg
            lr = self.load_rear_kg or REAR_CORNER.ms_kg
            load = (lf, lf, lr, lr)
        events = tuple(RoadEvent("pothole", x, d, ln, side)
                       for (x, d, ln), side in zip(self.potholes,
                                                   _alternate(len(self.potholes)), strict=True))
        return Scenario(
            road_class=self.road_class, speed_profile=self.speed_profile,
            duration_s=self.duration_s + self.start_offset_s, seed=self.seed, model=self.model,
            health=self.health, sensor=self.sensor, load_kg=load, friction_n=self.friction_n,
            topmount=self.topmount, events=events, front=front, rear=rear,
            ride_height_sensors=self.ride_height,
            topmount_params=replace(tm, k_n_per_m=tm.k_n_per_m * self.topmount_k_scale))

    def output_errors(self) -> Any:
        """The plant.output_errors.OutputErrors between the plant and the ECU (start offset,
        extra sensor errors; seeded by the run's seed)."""
        from plant.output_errors import OutputErrors

        return OutputErrors(skip_s=self.start_offset_s, noise_counts=self.extra_noise_counts,
                            bias_counts=self.extra_bias_counts, range_g=self.range_g,
                            seed=self.seed)

    def simulate_argv(self, log_path: str = "run.log") -> list[str]:
        """`shockbench simulate` argv writing exactly this run's ECU input as a CAN log:
        parsed back, it gives `scenario()` and `output_errors()`."""
        args = ["shockbench", "simulate", "--road", self.road_class,
                "--speed-profile", self.speed_profile,
                "--duration-s", _num(self.duration_s + self.start_offset_s),
                "--seed", str(self.seed), "--model", self.model, "--sensor", self.sensor,
                "--health", ",".join(f"{c}={_num(h)}" for c, h in zip(CORNERS, self.health,
                                                                       strict=True)),
                "--friction-n", _num(self.friction_n)]
        if self.load_front_kg is not None or self.load_rear_kg is not None:
            from plant.params import FRONT_CORNER, REAR_CORNER

            lf = self.load_front_kg or FRONT_CORNER.ms_kg
            lr = self.load_rear_kg or REAR_CORNER.ms_kg
            args += ["--load-kg", f"F={_num(lf)},R={_num(lr)}"]
        if not self.topmount:
            args.append("--no-topmount")
        if self.tyre_scale != 1.0:
            args += ["--tyre-scale", _num(self.tyre_scale)]
        if (self.spring_scale_front, self.spring_scale_rear) != (1.0, 1.0):
            args += ["--spring-scale",
                     f"F={_num(self.spring_scale_front)},R={_num(self.spring_scale_rear)}"]
        if self.topmount_k_scale != 1.0:
            args += ["--topmount-scale", _num(self.topmount_k_scale)]
        for (x, d, ln), side in zip(self.potholes, _alternate(len(self.potholes)),
                                    strict=True):
            args += ["--pothole", f"{_num(x)}:{_num(d)}:{_num(ln)}:{side}"]
        if self.start_offset_s:
            args += ["--skip-s", _num(self.start_offset_s)]
        if self.extra_noise_counts:
            args += ["--extra-noise-counts", _num(self.extra_noise_counts)]
        if self.extra_bias_counts:
            args += ["--extra-bias-counts", _num(self.extra_bias_counts)]
        if self.range_g != 16.0:
            args += ["--range-g", _num(self.range_g)]
        if not self.ride_height:
            args.append("--no-ride-height")
        return args + ["--log", log_path]

    def reproduce_command(self, suite: str, calibration_file: Path | None = None) -> str:
        """`shockbench simulate ... --log RUN.log && shockbench replay RUN.log --json`: the
        run's exact ECU input, then the ECU (of `calibration_file`, default the live ECU's
        calibration) over it (`shockbench eval --suite SUITE --only RUN_ID` reruns it with
        the campaign's metrics)."""
        log = f"{self.run_id}.log"
        replay = ["shockbench", "replay", log, "--json"]
        if calibration_file is not None:
            replay += ["--calibration", str(calibration_file)]
        return shlex.join(self.simulate_argv(log)) + " && " + shlex.join(replay)


def _num(x: float) -> str:
    """Shortest text that parses back to exactly x."""
    short = f"{x:g}"
    return short if float(short) == x else repr(float(x))


def _alternate(n: int) -> list[str]:
    return [("left", "right", "both")[i % 3] for i in range(n)]


# ---- the grid ----------------------------------------------------------------------------
@dataclass(frozen=True)
class SuiteConfig:
    n_monte_carlo: int
    min_duration_s: float
    max_duration_s: float
    target_km: float  # run length: time to cover this at the mean speed, clipped
    nasty_duration_s: float
    motorway_duration_s: float


SUITE_CONFIG = {
    "quick": SuiteConfig(n_monte_carlo=10, min_duration_s=150.0, max_duration_s=150.0,
                         target_km=3.0, nasty_duration_s=150.0, motorway_duration_s=200.0),
    "full": SuiteConfig(n_monte_carlo=120, min_duration_s=180.0, max_duration_s=480.0,
                        target_km=10.0, nasty_duration_s=360.0, motorway_duration_s=600.0),
}


def _duration(cfg: SuiteConfig, mean_kph: float) -> float:
    t = cfg.target_km * 3600.0 / max(mean_kph, 1.0)
    return float(np.clip(round(t / 10.0) * 10.0, cfg.min_duration_s, cfg.max_duration_s))


def _draw_health(rng: np.random.Generator) -> tuple[float, float, float, float]:
    if rng.random() < 0.3:  # whole car healthy: the false-alarm population
        h = rng.choice(HEALTHY_LEVELS, size=4)
    else:
        h = rng.choice(HEALTH_LEVELS, size=4)
    return tuple(float(x) for x in h)  # type: ignore[return-value]


QUICK_HEALTH = ((1.0, 0.6, 0.95, 0.75), (0.7, 1.0, 0.5, 0.9), (0.95, 0.9, 1.0, 0.8),
                (0.85, 0.95, 0.7, 1.0), (0.9, 1.0, 0.6, 0.95))
"""The quick suite's health patterns (every run has worn and healthy corners)."""


def _monte_carlo(suite: str, index: int, cfg: SuiteConfig, quick: bool) -> RunSpec:
    rng = np.random.default_rng([SUITE_SEED[suite], index])
    road = ROAD_CLASSES[index % len(ROAD_CLASSES)] if quick else str(rng.choice(ROAD_CLASSES))
    kind = rng.choice(["const", "const", "ramp", "stopgo"])
    if kind == "const":
        kph = float(np.round(rng.uniform(20.0, 140.0)))
        profile, mean_kph = f"{kph:g}", kph
    elif kind == "ramp":
        a, b = (float(np.round(x)) for x in rng.uniform(20.0, 140.0, size=2))
        ramp_s = float(np.round(rng.uniform(60.0, 240.0)))
        profile, mean_kph = f"ramp:{a:g}:{b:g}:{ramp_s:g}", 0.5 * (a + b)
    else:
        cruise = float(np.round(rng.uniform(30.0, 70.0)))
        profile, mean_kph = f"stopgo:{cruise:g}:60:8", 0.6 * cruise
    duration = _duration(cfg, mean_kph)
    ranges = (16.0, 16.0, 16.0, 8.0)
    return RunSpec(
        run_id=f"{suite}-{index:03d}", seed=SUITE_SEED[suite] * 1000 + index, road_class=road,
        speed_profile=profile, duration_s=duration,
        health=QUICK_HEALTH[index % len(QUICK_HEALTH)] if quick else _draw_health(rng),
        model="quarter" if rng.random() < 0.15 else "full",
        load_front_kg=float(np.round(rng.uniform(480.0, 700.0))),
        # the load range is the thesis front corner's (480-700 kg about its 566 kg design);
        # the rear corner (480 kg design, a softer spring) gets the same range relative to
        # its design mass: 407-594 kg (700 kg on it would rest on its hard stop)
        load_rear_kg=float(np.round(rng.uniform(480.0, 700.0) * REAR_LOAD_SCALE)),
        tyre_scale=float(np.round(rng.uniform(0.85, 1.15), 3)),
        spring_scale_front=float(np.round(rng.uniform(0.95, 1.05), 3)),
        spring_scale_rear=float(np.round(rng.uniform(0.95, 1.05), 3)),
        friction_n=float(np.round(rng.uniform(0.0, 150.0))),
        topmount=bool(rng.random() > 0.1),
        topmount_k_scale=float(np.round(rng.uniform(0.7, 1.5), 2)),
        extra_noise_counts=float(np.round(rng.uniform(0.0, 6.0), 1)),
        extra_bias_counts=float(np.round(rng.uniform(0.0, 150.0))),
        range_g=float(rng.choice(ranges)),
        start_offset_s=float(np.round(rng.uniform(5.0, 60.0))) if rng.random() < 0.3 else 0.0,
    )


def _nasty(suite: str, cfg: SuiteConfig, start: int) -> list[RunSpec]:
    """Stop-and-go, potholes, a long smooth motorway, heavy load on a rough road: each with
    a healthy car and with worn corners."""
    healthy = (1.0, 0.95, 1.0, 0.9)
    worn = (0.6, 1.0, 1.0, 0.75)
    d = cfg.nasty_duration_s
    cases: list[tuple[str, dict[str, Any]]] = [
        ("stop-and-go", dict(road_class="C", speed_profile="stopgo:40:60:10", duration_s=d)),
        ("potholes", dict(road_class="B", speed_profile="60", duration_s=d,
                          potholes=tuple((float(x), 0.06, 0.6)
                                         for x in np.arange(150.0, d * 60 / 3.6 - 50, 250.0)))),
        ("motorway", dict(road_class="A", speed_profile="130",
                          duration_s=cfg.motorway_duration_s)),
        ("heavy-rough", dict(road_class="D", speed_profile="60", duration_s=d,
                             load_front_kg=700.0,
                             load_rear_kg=float(np.round(700.0 * REAR_LOAD_SCALE)))),
    ]
    out = []
    i = start
    for name, kw in cases:
        for health in (healthy, worn):
            out.append(RunSpec(run_id=f"{suite}-{i:03d}", seed=SUITE_SEED[suite] * 1000 + i,
                               health=health, tag=name, **kw))
            i += 1
    return out


def suite_runs(suite: str, n_monte_carlo: int | None = None) -> list[RunSpec]:
    """Every run of `suite` ('quick' or 'full'): Monte Carlo draws, then the nasty cases."""
    if suite not in SUITES:
        raise ValueError(f"unknown suite {suite!r} (known: {', '.join(SUITES)})")
    cfg = SUITE_CONFIG[suite]
    n = cfg.n_monte_carlo if n_monte_carlo is None else n_monte_carlo
    runs = [_monte_carlo(suite, i, cfg, quick=suite == "quick") for i in range(n)]
    nasty = _nasty(suite, cfg, start=1000)
    if suite == "quick":  # one healthy and one worn case of two kinds keep it short
        nasty = [nasty[0], nasty[3], nasty[4], nasty[7]]
    return runs + nasty


# ---- one run -----------------------------------------------------------------------------
def ecu_view(spec: RunSpec, result: Any) -> Any:
    """Cut the start offset and apply the extra sensor errors (seeded by the run): the
    SimResult the ECU sees (plant.output_errors, as `shockbench simulate` applies them)."""
    return apply_output_errors(result, spec.output_errors())


RunEcu = Callable[[Any], Any]


def run_one(spec: RunSpec, suite: str = "quick", run_ecu: RunEcu | None = None,
            calibration: Any = None, calibration_file: Path | None = None,
            ecu_form: str = "numba") -> dict[str, Any]:
    """Simulate `spec`, run the ECU (a fresh core of `calibration`, default the live ECU's)
    over it, and measure: a JSON-able dict. `calibration_file`: where `calibration` came
    from, if not the default file (for the ECU digest and the reproduce command).
    `ecu_form`: the batch form that runs the core, "numba" (`ecu.batch.BatchEcu`) or "c"
    (`ecu.c_core.CEcu`, the C core)."""
    import time

    from plant.batch import run_batch
    from tools.evaluation import indicators, metrics
    from tools.evaluation.ecurun import default_core, ecu_digest
    from tools.evaluation.ecurun import run_ecu as streaming_ecu

    t0 = time.perf_counter()
    result = run_batch([spec.scenario()], workers=1)[0]
    t_sim = time.perf_counter() - t0
    view = ecu_view(spec, result)
    t0 = time.perf_counter()
    if run_ecu is None:
        # the batch form: bit-identical to the streaming core (tests/test_ecu_batch.py)
        trace = streaming_ecu(view, core=default_core(calibration), batch=True,
                              batch_form=ecu_form)
    else:
        trace = run_ecu(view)
    t_ecu = time.perf_counter() - t0
    m = metrics.run_metrics(trace, view.speed_kph, spec.health)
    ind = indicators.run_indicators(view)
    return {"run_id": spec.run_id, "spec": spec.as_dict(),
            "command": spec.reproduce_command(suite, calibration_file),
            "ecu_sha256": ecu_digest(calibration_file, ecu_form), "ecu_form": ecu_form,
            "metrics": m, "indicators": ind,
            "wall_s": {"plant": round(t_sim, 3), "ecu": round(t_ecu, 3)}}


def run_campaign(specs: Sequence[RunSpec], suite: str, jobs: int = 1, progress: bool = True,
                 on_result: Callable[[dict[str, Any]], None] | None = None,
                 calibration_file: Path | None = None,
                 ecu_form: str = "numba") -> list[dict[str, Any]]:
    """run_one over `specs` on `jobs` processes, with the ECU calibration of
    `calibration_file` (default: the live ECU's) in the batch form `ecu_form`; results in
    the order of `specs`."""
    from tqdm import tqdm

    from tools.evaluation.ecurun import load_calibration

    # one firmware + calibration snapshot for every run
    calibration = load_calibration(calibration_file)
    if ecu_form == "c":
        from ecu.c_core import build_library

        build_library(calibration)  # once, before the workers load it from the cache
    jobs = max(1, min(jobs, len(specs)))
    results: dict[str, dict[str, Any]] = {}
    bar = tqdm(total=len(specs), desc=f"eval {suite}", unit="run", disable=not progress,
               dynamic_ncols=True)
    try:
        if jobs == 1:
            for s in specs:
                _collect(results, run_one(s, suite, calibration=calibration,
                                          calibration_file=calibration_file,
                                          ecu_form=ecu_form), bar, on_result)
        else:
            with ProcessPoolExecutor(max_workers=jobs) as pool:
                futures = [pool.submit(run_one, s, suite, None, calibration, calibration_file,
                                       ecu_form) for s in specs]
                for f in as_completed(futures):
                    _collect(results, f.result(), bar, on_result)
    finally:
        bar.close()
    return [results[s.run_id] for s in specs]


def _collect(results: dict[str, dict[str, Any]], r: dict[str, Any], bar: Any,
             on_result: Callable[[dict[str, Any]], None] | None) -> None:
    results[r["run_id"]] = r
    bar.update(1)
    if on_result is not None:
        on_result(r)


def select(specs: Iterable[RunSpec], run_ids: Sequence[str]) -> list[RunSpec]:
    """The runs named in `run_ids` (ValueError naming any unknown id)."""
    by_id = {s.run_id: s for s in specs}
    unknown = [r for r in run_ids if r not in by_id]
    if unknown:
        raise ValueError(f"unknown run id {', '.join(unknown)} (e.g. {next(iter(by_id))})")
    return [by_id[r] for r in run_ids]


def default_jobs() -> int:
    return max(1, (os.cpu_count() or 1))
