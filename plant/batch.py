"""Many scenarios at once: threads run the GIL-free (numba nogil) kernels in parallel.

Threads rather than processes: forked workers measured slower here (results must be
pickled back, about 1 MB per vehicle-10 s), while the kernel, most of the work, runs
without the GIL.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor

from plant.scenario import Scenario
from plant.sim import SimResult, run


def run_batch(scenarios: Sequence[Scenario], workers: int | None = None) -> list[SimResult]:
    """plant.sim.run of each scenario, results in order, on `workers` threads (default:
    the CPU count)."""
    scenarios = list(scenarios)
    n = min(workers or os.cpu_count() or 1, len(scenarios))
    if n <= 1:
        return [run(s) for s in scenarios]
    run(Scenario(duration_s=0.005))  # load or compile the kernel once, not per thread
    with ThreadPoolExecutor(max_workers=n) as pool:
        return list(pool.map(run, scenarios))
