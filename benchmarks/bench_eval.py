"""Evaluation throughput: wall time per run of the campaign (plant, streaming ECU,
metrics), ECU microseconds per tick, and runs per hour on N processes.

    python benchmarks/bench_eval.py [--duration-s 60] [--runs 4] [--jobs 2]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

from tools.evaluation import campaign


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--duration-s", type=float, default=60.0)
    p.add_argument("--runs", type=int, default=4)
    p.add_argument("--jobs", type=int, default=2)
    a = p.parse_args(argv)
    specs = [replace(s, duration_s=a.duration_s, start_offset_s=0.0)
             for s in campaign.suite_runs("full")[:a.runs]]
    campaign.run_one(replace(specs[0], duration_s=1.0))  # JIT cache, imports
    one = campaign.run_one(specs[0], "full")
    ticks = a.duration_s * 200
    print(f"one run of {a.duration_s:g} s: plant {one['wall_s']['plant']:.2f} s, "
          f"ECU {one['wall_s']['ecu']:.2f} s ({1e6 * one['wall_s']['ecu'] / ticks:.0f} us/tick, "
          f"{a.duration_s / one['wall_s']['ecu']:.0f}x real time)")
    t0 = time.perf_counter()
    campaign.run_campaign(specs, "full", jobs=a.jobs, progress=False)
    wall = time.perf_counter() - t0
    print(f"{a.runs} runs on {a.jobs} processes: {wall:.1f} s, "
          f"{a.runs * a.duration_s / wall:.0f} simulated s per wall s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
