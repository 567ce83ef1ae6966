"""Plant throughput: the RK4 kernel alone (us per step on fixed inputs), simulated seconds
per wall second for one full vehicle, and corner-seconds per second for a batch of vehicles
on all cores.

    python benchmarks/bench_plant.py [--duration-s 60] [--vehicles 64] [--batch-duration-s 10]
                                     [--mode processes|threads|both]

The batch figure is wall time; the machine is shared, so it also prints the CPU seconds the
batch used (all workers; os.times) to tell a slow kernel from a busy machine.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from plant import corner as cn
from plant.batch import run_batch
from plant.integrate import new_solver_state, rk4_chunk
from plant.scenario import Scenario
from plant.sim import Simulator, run


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--duration-s", type=float, default=60.0)
    p.add_argument("--vehicles", type=int, default=64)
    p.add_argument("--batch-duration-s", type=float, default=10.0)
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--sensor", default="mems")
    p.add_argument("--dt-s", type=float, default=0.0005)
    p.add_argument("--mode", choices=("processes", "threads", "both"), default="both")
    a = p.parse_args(argv)

    t0 = time.perf_counter()
    run(Scenario(duration_s=0.1, dt_s=a.dt_s))  # JIT: compile or load the cache
    print(f"warm-up (JIT cache load or compile): {time.perf_counter() - t0:.2f} s")

    for friction_n in (50.0, 0.0):
        us = kernel_us_per_step(Scenario(road_class="D", speed_kph=60.0, duration_s=10.0,
                                         seed=3, friction_n=friction_n, dt_s=a.dt_s))
        print(f"kernel alone, full vehicle, class D, friction {friction_n:g} N: {us:.3f} us per "
              f"RK4 step (CPU, best of 5; {us / 16 * 1e3:.0f} ns per corner evaluation)")

    for model in ("full", "quarter"):
        sc = Scenario(road_class="C", speed_kph=80.0, duration_s=a.duration_s, model=model,
                      sensor=a.sensor, seed=1, dt_s=a.dt_s)
        t0 = time.perf_counter()
        run(sc)
        wall = time.perf_counter() - t0
        print(f"{model:7s} vehicle (4 corners, RK4 dt={a.dt_s * 1e3:g} ms): "
              f"{a.duration_s / wall:8.1f} simulated s per wall s "
              f"({4 * a.duration_s / wall:8.1f} corner-s/s)")

    scenarios = [Scenario(road_class="BCDE"[i % 4], speed_kph=40.0 + (i % 7) * 10,
                          duration_s=a.batch_duration_s, seed=i, sensor=a.sensor,
                          health=(1.0, 0.8, 0.6, 1.0), dt_s=a.dt_s)
                 for i in range(a.vehicles)]
    workers = a.workers or os.cpu_count() or 1
    corner_s = sum(4 * s.duration_s for s in scenarios)
    for mode in (("processes", "threads") if a.mode == "both" else (a.mode,)):
        c0 = _cpu_s()
        t0 = time.perf_counter()
        results = run_batch(scenarios, workers=workers, mode=mode)
        wall = time.perf_counter() - t0
        cpu = _cpu_s() - c0
        assert len(results) == len(scenarios)
        print(f"batch of {a.vehicles} full vehicles x {a.batch_duration_s:g} s on {workers} "
              f"{mode}: {wall:.2f} s wall, {corner_s / wall:8.1f} corner-s/s "
              f"(CPU {cpu:.2f} s: {corner_s / cpu:7.1f} corner-s per CPU-s)")
    return 0


def kernel_us_per_step(sc: Scenario) -> float:
    """CPU microseconds per RK4 step of rk4_chunk alone, on a precomputed road."""
    sim = Simulator(sc)
    n_out = sc.n_samples
    n = n_out * sim.decim
    zr, vr = sim._road(np.arange(2 * n + 1) * (0.5 * sc.dt_s))
    best = float("inf")
    for _ in range(5):
        y = sim.y.copy()
        acc = np.empty((n, 4, 2))
        truth = np.empty((n_out, 4, cn.N_AUX))
        c0 = time.process_time()
        rk4_chunk(sim.model, y, sim.params, sim.vel, sim.force, sim.curve_slope, sim.geom,
                  zr, vr, sc.dt_s, sim.decim, acc, truth, *new_solver_state(4))
        best = min(best, time.process_time() - c0)
    return 1e6 * best / n


def _cpu_s() -> float:
    """CPU seconds of this process, its threads and its finished children."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


if __name__ == "__main__":
    raise SystemExit(main())
