"""Speed of the batch ECU (ecu.batch, numba kernel) against the streaming EcuCore (CPython),
in corner-samples per second (one corner-sample = one corner's body and wheel sample of
one 5 ms tick), on simulated MEMS drives; checks the outputs are equal while at it.

Run: python benchmarks/bench_ecu_batch.py [--seconds 90] [--runs 8] [--repeat 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ecu.batch import BatchEcu, run_batch
from ecu.calibration_io import load_calibration
from ecu.core.pipeline import CoreInput, EcuCore
from plant.scenario import Scenario
from plant.sim import run

CORNERS = ("fl", "fr", "rl", "rr")


def _drive(seconds: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    r = run(Scenario(road_class="BCD"[seed % 3], speed_kph=40.0 + 20.0 * (seed % 4),
                     duration_s=seconds, sensor="mems", seed=seed,
                     health=(0.7, 1.0, 0.9, 1.0)))
    body = np.stack([r.body_raw[c] for c in CORNERS], axis=1)
    wheel = np.stack([r.wheel_raw[c] for c in CORNERS], axis=1)
    return body, wheel


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=90.0, help="simulated seconds per run")
    ap.add_argument("--runs", type=int, default=8, help="runs in the batch")
    ap.add_argument("--repeat", type=int, default=3, help="timed repeats (best is shown)")
    args = ap.parse_args()
    cal = load_calibration(None)
    drives = [_drive(args.seconds, s) for s in range(args.runs)]
    bs = np.stack([d[0] for d in drives])
    ws = np.stack([d[1] for d in drives])
    samples = bs.shape[0] * bs.shape[1] * 4
    t0 = time.perf_counter()
    BatchEcu(cal).run(bs[0, :400], ws[0, :400])  # numba: compile or load the cache
    print(f"kernel compile/load: {time.perf_counter() - t0:.2f} s")
    best = float("inf")
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        outs = run_batch(cal, bs, ws)
        best = min(best, time.perf_counter() - t0)
    print(f"batch:     {args.runs} runs x {args.seconds:g} s = {samples} corner-samples in "
          f"{best:.3f} s -> {samples / best:,.0f} corner-samples/s (best of {args.repeat})")
    # streaming reference on the first run (CPython, one core), compared tick by tick
    core = EcuCore(cal)
    b, w = bs[0].tolist(), ws[0].tolist()
    ok = (True, True, True, True)
    t0 = time.perf_counter()
    states = []
    for k in range(len(b)):
        out = core.step(CoreInput(k, tuple(b[k]), tuple(w[k]), ok, -1))  # type: ignore[arg-type]
        if k == 0:
            core.start_operation_cycle()
        states.append((*(c.state for c in out.corners), *(c.health_q15 for c in out.corners),
                       *out.dtc_status))
    dt = time.perf_counter() - t0
    n1 = len(b) * 4
    print(f"streaming: 1 run  x {args.seconds:g} s = {n1} corner-samples in {dt:.3f} s -> "
          f"{n1 / dt:,.0f} corner-samples/s")
    o = outs[0]
    got = np.concatenate([o.state, o.health_q15, o.dtc_status], axis=1)
    same = np.array_equal(got, np.array(states))
    print(f"speed-up: {samples / best / (n1 / dt):.0f}x; run 0 batch == streaming "
          f"(state, health, DTC status, every tick): {same}")


if __name__ == "__main__":
    main()
