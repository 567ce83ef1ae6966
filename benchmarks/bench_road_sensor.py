"""Throughput of the road generator and the accelerometer model (prints figures).

Run: /work/devvenv/bin/python benchmarks/bench_road_sensor.py
"""

from __future__ import annotations

import time

import numpy as np

from plant.road import generate_track
from plant.sensor import Accelerometer, AccelSpec

INPUT_HZ = 2000
OUTPUT_HZ = 200
N_SENSORS = 8  # 4 corners x (body, wheel)
SIM_S = 60.0


def bench_sensor(chunk_s: float) -> float:
    """Simulated seconds per wall second for N_SENSORS fed in chunks of chunk_s."""
    rng = np.random.default_rng(0)
    sensors = [Accelerometer(AccelSpec.mems(rng), OUTPUT_HZ, rng) for _ in range(N_SENSORS)]
    n_chunk = int(round(chunk_s * INPUT_HZ))
    n_chunks = int(SIM_S / chunk_s)
    chunk = 9.80665 + rng.normal(0.0, 2.0, n_chunk)
    start = time.perf_counter()
    for _ in range(n_chunks):
        for sensor in sensors:
            sensor.read(chunk, INPUT_HZ)
    return n_chunks * chunk_s / (time.perf_counter() - start)


def main() -> None:
    for chunk_s in (1.0, 0.1, 0.02, 0.005):
        print(f"sensor: {N_SENSORS} MEMS sensors, {INPUT_HZ} Hz in, {OUTPUT_HZ} Hz out, "
              f"chunks of {chunk_s * 1000:g} ms: {bench_sensor(chunk_s):8.0f} x real time")
    for length_m in (2000.0, 20000.0, 100000.0):
        start = time.perf_counter()
        generate_track("C", length_m, seed=1, dx_m=0.02)
        print(f"road: class C, {length_m / 1000:g} km at dx 0.02 m: "
              f"{time.perf_counter() - start:.3f} s")


if __name__ == "__main__":
    main()
