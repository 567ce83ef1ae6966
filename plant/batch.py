"""Many scenarios at once: threads run the (GIL-free, numba nogil) kernels in parallel."""

from __future__ import annotations

import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor

from plant.scenario import Scenario
from plant.sim import SimResult, run


def run_batch(scenarios: Sequence[Scenario], workers: int | None = None) -> list[SimResult]:
    """plant.sim.run of each scenario, in order, on `workers` threads (default: CPU count)."""
    n = workers or min(len(scenarios), os.cpu_count() or 1) or 1
    if n == 1:
        return [run(s) for s in scenarios]
    with ThreadPoolExecutor(max_workers=n) as pool:
        return list(pool.map(run, scenarios))
