"""Plant throughput: simulated seconds per wall second for one full vehicle, and
corner-seconds per second for a batch of vehicles on all cores.

    python benchmarks/bench_plant.py [--duration-s 60] [--vehicles 64] [--batch-duration-s 10]
                                     [--mode processes|threads|both]

The batch figure is wall time; the machine is shared, so it also prints the CPU seconds the
batch used (all workers; os.times) to tell a slow kernel from a busy machine.
"""

from __future__ import annotations

import argparse
import os
import time

from plant.batch import run_batch
from plant.scenario import Scenario
from plant.sim import run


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


def _cpu_s() -> float:
    """CPU seconds of this process, its threads and its finished children."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


if __name__ == "__main__":
    raise SystemExit(main())
