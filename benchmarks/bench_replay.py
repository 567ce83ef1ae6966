"""Replay throughput against the floor any replay pays, and the one-hour projection.

    python benchmarks/bench_replay.py [--seconds 60] [--log FILE] [--repeat 3]
                                      [--no-streaming] [--c] [--c-node] [--mypyc-dir DIR]

- floor: python-can's `can.LogReader` over the log, decoding every frame the DBC knows with
  cantools (`Message.decode(data, scaling=False, decode_choices=False)`, what the ECU does).
- read: `tools.replay.read_log` alone (python-can's reader plus bad-line bookkeeping).
- batch: `replay_file(..., engine="batch")`: the log read into arrays, E2E and signals
  vectorised, the numba batch ECU (ecu.batch), the node's output frames (tools/replay/fast.py).
- c (with `--c`): `replay_file(..., engine="c")`: the batch engine with the C core
  (c/shockbench_core.h compiled here) instead of the numba kernel; outputs must be
  bit-identical to batch.
- c-node (with `--c-node`): `replay_file(..., engine="c-node")`: every frame through the C
  node and core (c/shockbench_node.h, one ctypes call per frame); outputs must be
  bit-identical to batch.
- aligned: the batch engine on the same log with one ACCEL frame's CRC broken (candump logs
  only), so it takes its general route: the node's E2E receivers and TickAligner in Python.
- streaming: `replay_file(..., engine="streaming")`: every frame through EcuNode and the pure
  Python EcuCore (the reference). The two must send bit-identical frames (sha256 compared).
- split: the streaming replay with EcuCore.step timed (CPU time of this thread): the core's
  cost per 200 Hz sample tick, and everything else per frame.
- with `--mypyc-dir DIR`: ecu/core compiled by mypyc into DIR (built there on first use, the
  same source files), streaming replay again; output frames must be bit-identical.

The log is `--log FILE` or `--seconds` of 4-corner plant frames (plant.frames encoder) from
seeded band-limited random accelerations (the ECU's work per tick is bounded and does not
depend on the values). One hour of 4-corner driving is 3600 * 860 input frames; the
projection scales the measured rate (fixed costs such as loading the numba kernel are then
counted per frame of the benchmark log: pass `--seconds 3600 --no-streaming` to time a real
hour).
"""

from __future__ import annotations

import argparse
import hashlib
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import can
import numpy as np
from scipy import signal

REPO = Path(__file__).resolve().parents[1]
CORE_MODULES = ("fixmath", "biquad", "linsolve", "calibration", "plausibility", "dtc",
                "estimator", "pipeline")
FRAMES_PER_HOUR = 3600 * (4 * 200 + 50 + 10)  # ACCEL x4 at 200 Hz, speed 50 Hz, cycle 10 Hz


def make_log(path: Path, seconds: float, seed: int = 1) -> int:
    from plant.frames import write_log

    rng = np.random.default_rng(seed)
    n = int(seconds * 200)
    sos_body = signal.butter(2, [0.8, 3.0], btype="band", fs=200, output="sos")
    sos_wheel = signal.butter(2, [5.0, 20.0], btype="band", fs=200, output="sos")
    corners = ("fl", "fr", "rl", "rr")

    def counts(sos: np.ndarray, scale: float) -> np.ndarray:
        x = signal.sosfilt(sos, rng.standard_normal(n)) * scale
        return np.clip(np.rint(2048 + x), -32768, 32767).astype(np.int16)

    result = SimpleNamespace(
        time_s=1.7e9 + np.arange(n) / 200.0, speed_kph=np.full(n, 80.0), corners=corners,
        body_raw={c: counts(sos_body, 300.0) for c in corners},
        wheel_raw={c: counts(sos_wheel, 3000.0) for c in corners},
    )
    return write_log(result, path)


def break_one_crc(text: str) -> str:
    """The candump text with the CRC byte of its first ACCEL_FL frame inverted."""
    lines = text.splitlines(keepends=True)
    for k, line in enumerate(lines):
        head, sep, data = line.rstrip("\n").partition(" 100#")
        if sep:
            lines[k] = f"{head}{sep}{int(data[:2], 16) ^ 0xFF:02X}{data[2:]}\n"
            return "".join(lines)
    raise ValueError("no ACCEL_FL frame in the log")


def best_of(repeat: int, fn: Callable[[], Any]) -> tuple[float, Any]:
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def floor(path: Path) -> int:
    from dbc import load_database

    db = load_database()
    by_id = {m.frame_id: m for m in db.messages}
    n = 0
    for msg in can.LogReader(path):
        m = by_id.get(msg.arbitration_id)
        if m is not None and not msg.is_error_frame:
            m.decode(msg.data, decode_choices=False, scaling=False)  # type: ignore[arg-type]
            n += 1
    return n


def read_only(path: Path) -> int:
    from tools.replay import read_log

    return sum(1 for _ in read_log(path))


def replay(path: Path, engine: str = "streaming", aligned: bool = False) -> tuple[int, str]:
    from tools.replay import replay_file

    r = replay_file(path, keep_outputs=True, engine=engine)
    assert r.engine == engine
    assert engine != "batch" or (r.engine_reason is not None) == aligned, r.engine_reason
    digest = hashlib.sha256()
    for m in r.outputs:
        digest.update(m.arbitration_id.to_bytes(4, "little") + bytes(m.data))
    return r.stats.frames_read, f"{len(r.outputs)} frames sha256 {digest.hexdigest()[:16]}"


class _TimedCore:
    """Passes calls to the core, summing the thread CPU time spent in step()."""

    def __init__(self, core: object) -> None:
        self.core = core
        self.step_s = 0.0

    def step(self, inp: object) -> object:
        t0 = time.thread_time()
        out = self.core.step(inp)  # type: ignore[attr-defined]
        self.step_s += time.thread_time() - t0
        return out

    def start_operation_cycle(self) -> None:
        self.core.start_operation_cycle()  # type: ignore[attr-defined]

    def dtc_snapshot(self) -> tuple[int, ...]:
        return self.core.dtc_snapshot()  # type: ignore[attr-defined,no-any-return]


def split(path: Path, repeat: int) -> tuple[float, float]:
    """(core CPU us per tick, CPU us per frame outside the core), best of `repeat`."""
    from tools.replay import replay_file
    from tools.replay.engine import build_core

    best = None
    for _ in range(repeat):
        core = _TimedCore(build_core())
        t0 = time.thread_time()
        r = replay_file(path, core=core, engine="streaming")
        total = time.thread_time() - t0
        if best is None or total < best[0]:
            best = (total, core.step_s, r.stats.frames_read, r.node["ticks"])
    total, core_s, frames, ticks = best  # type: ignore[misc]
    return core_s * 1e6 / ticks, (total - core_s) * 1e6 / frames


def build_mypyc(out: Path) -> None:
    """Compile the ecu/core sources with mypyc into `out` (once)."""
    marker = out / "ecu" / "core" / "pipeline.py"
    if marker.exists() and any((out / "ecu" / "core").glob("pipeline*.so")):
        return
    import shutil

    (out / "ecu").mkdir(parents=True, exist_ok=True)
    shutil.rmtree(out / "ecu" / "core", ignore_errors=True)
    shutil.copytree(REPO / "ecu" / "core", out / "ecu" / "core",
                    ignore=shutil.ignore_patterns("__pycache__"))
    (out / "ecu" / "__init__.py").write_text("")
    mypyc = Path(sys.executable).with_name("mypyc")
    files = [f"ecu/core/{m}.py" for m in CORE_MODULES]
    subprocess.run([str(mypyc), *files], cwd=out, check=True, stdout=subprocess.DEVNULL)


def replay_compiled(path: Path, build: Path, repeat: int) -> tuple[float, str]:
    """Replay in a child process whose ecu.core comes from the mypyc build."""
    code = (
        "import sys, time, ecu; sys.path.insert(0, sys.argv[1]); "
        "ecu.__path__.insert(0, sys.argv[1] + '/ecu'); "
        "import ecu.core.pipeline as p; assert p.__file__.endswith('.so'), p.__file__; "
        "sys.path.insert(0, sys.argv[3]); from bench_replay import replay, best_of; "
        "t, out = best_of(int(sys.argv[4]), lambda: replay(sys.argv[2])); "
        "print(t); print(out[1])"
    )
    res = subprocess.run([sys.executable, "-c", code, str(build), str(path),
                          str(Path(__file__).parent), str(repeat)],
                         check=True, capture_output=True, text=True, cwd=REPO)
    t_s, digest = res.stdout.strip().splitlines()[-2:]
    return float(t_s), digest


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=60.0, help="synthetic log length")
    ap.add_argument("--log", type=Path, help="benchmark this log instead")
    ap.add_argument("--repeat", type=int, default=3, help="best of N (default 3)")
    ap.add_argument("--mypyc-dir", type=Path, help="also replay with a mypyc build of ecu/core")
    ap.add_argument("--c", action="store_true", help="also the c engine (the C core)")
    ap.add_argument("--c-node", action="store_true",
                    help="also the c-node engine (the C node and core)")
    ap.add_argument("--no-streaming", action="store_true",
                    help="skip the streaming engine (long logs)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = args.log or Path(tmp) / "bench.log"
        if args.log is None:
            t0 = time.perf_counter()
            make_log(path, args.seconds)
            print(f"(log written in {time.perf_counter() - t0:.1f} s)")
        broken = None
        if path.suffix == ".log":
            broken = Path(tmp) / "broken.log"
            broken.write_text(break_one_crc(path.read_text()))
        t0 = time.perf_counter()
        n, digest_b = replay(path, "batch")  # first run: loads (or compiles) the numba kernel
        t_cold = time.perf_counter() - t0
        # interleaved, best of N each: the machine is shared, load comes and goes
        t_floor = t_read = t_batch = t_stream = t_aligned = t_ccore = t_cnode = float("inf")
        digest = digest_cc = digest_cn = None
        if args.c:
            replay(path, "c")  # first run: builds (or loads) the C library
        if args.c_node:
            replay(path, "c-node")
        for _ in range(args.repeat):
            t, n_floor = best_of(1, lambda: floor(path))
            t_floor = min(t_floor, t)
            t, n_read = best_of(1, lambda: read_only(path))
            t_read = min(t_read, t)
            t, (n, digest_b) = best_of(1, lambda: replay(path, "batch"))
            t_batch = min(t_batch, t)
            if args.c:
                t, (n, digest_cc) = best_of(1, lambda: replay(path, "c"))
                t_ccore = min(t_ccore, t)
            if args.c_node:
                t, (n, digest_cn) = best_of(1, lambda: replay(path, "c-node"))
                t_cnode = min(t_cnode, t)
            if broken is not None:
                t, _ = best_of(1, lambda: replay(broken, "batch", aligned=True))
                t_aligned = min(t_aligned, t)
            if not args.no_streaming:
                t, (n, digest) = best_of(1, lambda: replay(path))
                t_stream = min(t_stream, t)
        print(f"log: {path.name if args.log else f'{args.seconds:g} s synthetic'}, {n} frames")
        print(f"floor  (LogReader + cantools decode): {n_floor / t_floor:10.0f} frames/s")
        print(f"read   (tools.replay.read_log):       {n_read / t_read:10.0f} frames/s")
        fps_b = n / t_batch
        print(f"batch  (engine=batch, numba ECU):     {fps_b:10.0f} frames/s, "
              f"ratio to floor {t_batch / t_floor:.2f}, "
              f"1 h of 4-corner driving in {FRAMES_PER_HOUR / fps_b:.0f} s "
              f"(first run {t_cold:.2f} s: {n / t_cold:.0f} frames/s)")
        print(f"       outputs: {digest_b}")
        for wanted, label, t_c, digest_c in (
                (args.c, "c      (engine=c, the C core):       ", t_ccore, digest_cc),
                (args.c_node, "c-node (engine=c-node, C node+core): ", t_cnode, digest_cn)):
            if wanted:
                fps_c = n / t_c
                same = "bit-identical" if digest_c == digest_b else f"DIFFERENT ({digest_c})"
                print(f"{label}{fps_c:10.0f} frames/s, ratio to floor {t_c / t_floor:.2f}, "
                      f"1 h in {FRAMES_PER_HOUR / fps_c:.0f} s, outputs {same} to batch")
        if broken is not None:
            fps_a = n / t_aligned
            print(f"aligned (batch, general route):       {fps_a:10.0f} frames/s, "
                  f"ratio to floor {t_aligned / t_floor:.2f}, "
                  f"1 h in {FRAMES_PER_HOUR / fps_a:.0f} s")
        if args.no_streaming:
            return
        fps = n / t_stream
        print(f"stream (engine=streaming, Python ECU):{fps:10.0f} frames/s, "
              f"ratio to floor {t_stream / t_floor:.2f}, "
              f"1 h of 4-corner driving in {FRAMES_PER_HOUR / fps:.0f} s")
        same = "bit-identical" if digest == digest_b else "DIFFERENT"
        print(f"       outputs: {digest} (batch {same})")
        core_us, rest_us = split(path, args.repeat)
        print(f"split  (CPU time): EcuCore.step {core_us:.1f} us per tick "
              f"({core_us / 4:.1f} us per ACCEL frame); outside the core {rest_us:.1f} us "
              f"per frame (floor {t_floor * 1e6 / n_floor:.1f} us per frame, wall)")
        if args.mypyc_dir is not None:
            build_mypyc(args.mypyc_dir.resolve())
            t_c, digest_c = replay_compiled(path, args.mypyc_dir.resolve(), args.repeat)
            fps_c = n / t_c
            same = "bit-identical" if digest_c == digest else f"DIFFERENT ({digest_c})"
            print(f"replay (mypyc ecu/core):              {fps_c:10.0f} frames/s, "
                  f"ratio to floor {t_c / t_floor:.2f}, "
                  f"1 h in {FRAMES_PER_HOUR / fps_c:.0f} s, outputs {same}")


if __name__ == "__main__":
    main()
