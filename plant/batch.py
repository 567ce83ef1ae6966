"""Many scenarios at once, on every core: a pool of worker processes running plant.sim.run.

Processes, not threads: the numba kernel releases the GIL, but road sampling, the statics
and the sensor model (numpy / scipy) hold it, about a quarter of the work, so threads
measured no faster than one core. Workers are forked where the platform allows (they
inherit the loaded kernels: no JIT cache load per worker), otherwise started by
forkserver / spawn. A result travels back as its int16 counts (accelerometer and ride
height), truth arrays and parameters only (the m/s^2 views are recomputed here, bit for
bit as `run` makes them).
`mode="threads"` keeps the former thread pool. Each worker tells glibc to keep freed
blocks in its heap (mallopt): a fresh process otherwise maps and unmaps every large array
anew, and the page faults cost 15 % of the batch's CPU time.
"""

from __future__ import annotations

import ctypes
import multiprocessing as mp
import os
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from typing import Any

from plant.scenario import Scenario
from plant.sim import SimResult, run

MODES = ("processes", "threads")


def run_batch(scenarios: Sequence[Scenario], workers: int | None = None,
              mode: str = "processes") -> list[SimResult]:
    """plant.sim.run of each scenario, results in order, on `workers` processes (default:
    the CPU count) or threads (mode="threads"); the results equal `run`'s exactly."""
    if mode not in MODES:
        raise ValueError(f"unknown batch mode {mode!r} (known: {', '.join(MODES)})")
    scenarios = list(scenarios)
    n = min(workers or os.cpu_count() or 1, len(scenarios))
    if n <= 1:
        return [run(s) for s in scenarios]
    run(Scenario(duration_s=0.005))  # load or compile the kernel once (forked workers share it)
    if mode == "threads":
        with ThreadPoolExecutor(max_workers=n) as pool:
            return list(pool.map(run, scenarios))
    with ProcessPoolExecutor(max_workers=n, mp_context=_context(),
                             initializer=_keep_freed_memory) as pool:
        return [_unpack(p) for p in pool.map(_run_packed, scenarios, chunksize=1)]


def _keep_freed_memory() -> None:
    """Worker start: let glibc keep freed blocks (the per-vehicle arrays, 1-3 MB each) in
    the heap instead of unmapping them, which costs page faults on every new array."""
    try:
        libc = ctypes.CDLL(None)
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # not glibc: nothing to tune
        return
    m_trim_threshold, m_mmap_threshold = -1, -3
    mallopt(m_mmap_threshold, 32 << 20)
    mallopt(m_trim_threshold, 256 << 20)


def _context() -> Any:
    methods = mp.get_all_start_methods()
    for method in ("fork", "forkserver", "spawn"):
        if method in methods:
            return mp.get_context(method)
    raise RuntimeError("no multiprocessing start method available")  # pragma: no cover


def _run_packed(scenario: Scenario) -> tuple[Any, ...]:
    r = run(scenario)
    return (r.time_s, r.speed_kph, r.corners, r.body_raw, r.wheel_raw, r.truth, r.params,
            r.ride_raw)


def _unpack(packed: tuple[Any, ...]) -> SimResult:
    time_s, speed_kph, corners, body_raw, wheel_raw, truth, params, ride_raw = packed
    return SimResult(time_s=time_s, speed_kph=speed_kph, corners=corners, body_raw=body_raw,
                     wheel_raw=wheel_raw, truth=truth, params=params, ride_raw=ride_raw)
