"""The ECU core in C (c/shockbench_core.h): speed on this machine, struct sizes, and the
same outputs as the Python EcuCore on a plant drive.

    python benchmarks/bench_c_core.py [--duration-s 120] [--repeat 20] [--opt -O2]

Simulates one drive (full vehicle, class C, 80 km/h, MEMS sensors, FL worn h = 0.6, ride
heights), compiles a driver with the machine's C compiler at `--opt` (the shipped
calibration as a generated header), and times `sb_core_step` over the drive `--repeat`
times (inputs read into memory first; a fresh core per pass). Prints ticks per second and
the multiple of real time (200 Hz, four corners per tick), the median of five timings,
`sizeof` of the estimator, the whole core and its parts, and checks that the C and the
Python EcuCore end the drive with the same states, healths and DTC status bytes.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ecu.calibration_c import calibration_to_c_header  # noqa: E402
from ecu.calibration_io import load_calibration  # noqa: E402
from ecu.core.pipeline import CoreInput, EcuCore  # noqa: E402
from plant.scenario import Scenario  # noqa: E402
from plant.sim import run  # noqa: E402
from tools.evaluation.ecurun import ride_inputs  # noqa: E402

REPO = Path(__file__).resolve().parents[1]

DRIVER = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "shockbench_calibration.h"
#include "shockbench_core.h"

static sb_core_t core;

int main(int argc, char **argv) {
    long n, k, i;
    int rep, repeat = atoi(argv[1]), c;
    int16_t *in;
    double best[5];
    struct timespec t0, t1;
    uint64_t check = 0;
    if (scanf("%ld", &n) != 1) return 2;
    in = malloc(sizeof(int16_t) * (size_t)n * 16);
    if (!in) return 2;
    for (k = 0; k < n * 16; k++) {
        int v;
        if (scanf("%d", &v) != 1) return 2;
        in[k] = (int16_t)v;
    }
    for (i = 0; i < 5; i++) {
        clock_gettime(CLOCK_MONOTONIC, &t0);
        for (rep = 0; rep < repeat; rep++) {
            sb_core_init(&core, &SHOCKBENCH_CALIBRATION, 0);
            for (k = 0; k < n; k++) {
                const int16_t *r = in + 16 * k;
                uint8_t ok[4] = {1, 1, 1, 1}, fresh[4];
                for (c = 0; c < 4; c++) fresh[c] = (uint8_t)r[12 + c];
                sb_core_step(&core, r, r + 4, ok, 80 * 128, r + 8, fresh);
            }
            check += core.corners[0].health_q15;
        }
        clock_gettime(CLOCK_MONOTONIC, &t1);
        best[i] = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
    }
    printf("%f %f %f %f %f\n", best[0], best[1], best[2], best[3], best[4]);
    printf("%lu %lu %lu %lu %lu %lu %lu\n", (unsigned long)sizeof(sb_est_t),
           (unsigned long)sizeof(sb_core_t), (unsigned long)sizeof(sb_corner_mon_t),
           (unsigned long)sizeof(sb_ride_mon_t), (unsigned long)sizeof(sb_dtc_t),
           (unsigned long)sizeof(sb_ff_t), (unsigned long)sizeof(sb_ff_record_t));
    for (c = 0; c < 4; c++) printf("%d %d ", core.corners[c].state, core.corners[c].health_q15);
    for (c = 0; c < SB_N_DTC; c++) printf("%d ", core.dtc.status_u8[c]);
    printf("\n%lu\n", (unsigned long)check);
    free(in);
    return 0;
}
"""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration-s", type=float, default=120.0)
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--opt", default="-O2", help="compiler optimisation flag (default -O2)")
    args = ap.parse_args(argv)
    cc = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if cc is None:
        print("no C compiler on this machine", file=sys.stderr)
        return 2
    cal = load_calibration()
    r = run(Scenario(road_class="C", speed_kph=80.0, duration_s=args.duration_s, seed=4,
                     model="full", sensor="mems", health=(0.6, 1.0, 0.9, 1.0), friction_n=40.0))
    body = np.stack([r.body_raw[c] for c in r.corners], 1)
    wheel = np.stack([r.wheel_raw[c] for c in r.corners], 1)
    n = body.shape[0]
    rides = ride_inputs(r, n)
    assert rides is not None
    ride, fresh = np.asarray(rides[0]), np.asarray(rides[1]).astype(np.int64)
    rows = np.hstack([body, wheel, ride, fresh]).astype(np.int64)
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        (t / "shockbench_calibration.h").write_text(calibration_to_c_header(cal))
        (t / "bench.c").write_text(DRIVER)
        subprocess.run([cc, "-std=c99", args.opt, "-I", str(REPO / "c"), "-I", str(t), "-o",
                        str(t / "bench"), str(t / "bench.c")], check=True)
        text = f"{n}\n" + "\n".join(" ".join(map(str, row)) for row in rows.tolist()) + "\n"
        out = subprocess.run([str(t / "bench"), str(args.repeat)], input=text,
                             capture_output=True, text=True, check=True).stdout.splitlines()
        cc_version = subprocess.run([cc, "--version"], capture_output=True,
                                    text=True).stdout.splitlines()[0]
    times = sorted(float(x) for x in out[0].split())
    sizes = [int(x) for x in out[1].split()]
    ticks = n * args.repeat
    med = times[2]
    print(f"compiler: {cc_version} {args.opt}")
    print(f"drive: {args.duration_s:.0f} s, {n} ticks x {args.repeat} passes; median of 5 "
          f"timings {med:.3f} s (min {times[0]:.3f})")
    print(f"sb_core_step: {ticks / med:,.0f} ticks/s = {ticks / med / 200:,.0f}x real time "
          f"(4 corners per tick), {med / ticks * 1e6:.2f} us per tick")
    print(f"sizeof: sb_est_t {sizes[0]} B ({sizes[0] / 4:.0f} per corner), sb_core_t "
          f"{sizes[1]} B, accelerometer monitors {sizes[2]} B per corner, ride monitor "
          f"{sizes[3]} B, event memory {sizes[4]} B, freeze frames {sizes[5]} B "
          f"(record {sizes[6]} B)")
    core = EcuCore(cal)
    ok = (True,) * 4
    for k, row in enumerate(rows.tolist()):
        o = core.step(CoreInput(k + 1, tuple(row[0:4]), tuple(row[4:8]), ok, 80 * 128,
                                tuple(row[8:12]), tuple(bool(x) for x in row[12:16])))
    want = [v for s in o.corners for v in (s.state, s.health_q15)] + list(o.dtc_status)
    got = [int(x) for x in out[2].split()]
    same = got == want
    print(f"final states, healths and DTC status bytes equal to the Python EcuCore: {same} "
          f"(FL state {want[0]}, health {want[1] / 32768:.3f})")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
