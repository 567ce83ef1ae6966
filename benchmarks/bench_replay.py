"""Replay throughput against the floor any replay pays, and the one-hour projection.

    python benchmarks/bench_replay.py [--seconds 60] [--log FILE] [--repeat 3]
                                      [--mypyc-dir DIR]

- floor: python-can's `can.LogReader` over the log, decoding every frame the DBC knows with
  cantools (`Message.decode(data, scaling=False, decode_choices=False)`, what the ECU does).
- read: `tools.replay.read_log` alone (python-can's reader plus bad-line bookkeeping).
- replay: `tools.replay.replay_file`: the whole ECU (E2E checks, alignment, EcuCore, outputs).
- split: the same replay with EcuCore.step timed (CPU time of this thread): the core's cost
  per 200 Hz sample tick, and everything else per frame (reader, E2E, decode, alignment,
  output encoding), which is what this repository can speed up outside the firmware core.
- with `--mypyc-dir DIR`: ecu/core compiled by mypyc into DIR (built there on first use, the
  same source files), replayed again; the ECU's output frames must be bit-identical.

The log is `--log FILE` or `--seconds` of 4-corner plant frames (plant.frames encoder) from
seeded band-limited random accelerations (the ECU's work per tick is bounded and does not
depend on the values). One hour of 4-corner driving is 3600 * 860 input frames.
"""

from __future__ import annotations

import argparse
import hashlib
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace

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


def best_of(repeat: int, fn) -> tuple[float, object]:  # noqa: ANN001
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
            m.decode(msg.data, decode_choices=False, scaling=False)
            n += 1
    return n


def read_only(path: Path) -> int:
    from tools.replay import read_log

    return sum(1 for _ in read_log(path))


def replay(path: Path) -> tuple[int, str]:
    from tools.replay import replay_file

    r = replay_file(path, keep_outputs=True)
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
        r = replay_file(path, core=core)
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
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = args.log or Path(tmp) / "bench.log"
        if args.log is None:
            make_log(path, args.seconds)
        # interleaved, best of N each: the machine is shared, load comes and goes
        t_floor = t_read = t_replay = float("inf")
        for _ in range(args.repeat):
            t, n_floor = best_of(1, lambda: floor(path))
            t_floor = min(t_floor, t)
            t, n_read = best_of(1, lambda: read_only(path))
            t_read = min(t_read, t)
            t, (n, digest) = best_of(1, lambda: replay(path))
            t_replay = min(t_replay, t)
        fps = n / t_replay
        print(f"log: {path.name if args.log else f'{args.seconds:g} s synthetic'}, {n} frames")
        print(f"floor  (LogReader + cantools decode): {n_floor / t_floor:10.0f} frames/s")
        print(f"read   (tools.replay.read_log):       {n_read / t_read:10.0f} frames/s")
        print(f"replay (pure Python ECU):             {fps:10.0f} frames/s, "
              f"ratio to floor {t_replay / t_floor:.2f}, "
              f"1 h of 4-corner driving in {FRAMES_PER_HOUR / fps:.0f} s")
        print(f"       outputs: {digest}")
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
