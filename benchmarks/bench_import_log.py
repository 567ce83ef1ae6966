"""`shockbench import-log` throughput: a foreign car's log decoded, gridded, resampled and
written as Shockbench frames.

    python benchmarks/bench_import_log.py [--seconds 600] [--rate-hz 200] [--suffix .blf]

The log is written here under tests/fixtures/foreign_car.dbc: body accelerometers of four
corners in one message, the wheels in two (one Motorola, one axis pointing down), speed and
ride level at 50 Hz, a climate frame at 2 Hz; random accelerations about +1 g, every frame
jittered by up to 0.5 ms (at --rate-hz 200, or 1000: then resampled to 200 Hz). The time is
`tools.log_import.import_log` plus `tools.csv_import.write_candump`, measured with
time.perf_counter, best of --repeat.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import can
import cantools
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tools.csv_import import write_candump  # noqa: E402
from tools.log_import import import_log, parse_signal_map  # noqa: E402

DBC = ROOT / "tests" / "fixtures" / "foreign_car.dbc"
CORNERS = ("FL", "FR", "RL", "RR")
SIGNALS = ["speed_kph=ESP_SPEED.VEH_SPEED"] + [f"body_{c.lower()}=BODY_ACC.AZ_{c}"
                                              for c in CORNERS] + [
    "wheel_fl=WHEEL_ACC_F.AZ_WHL_FL", "wheel_fr=WHEEL_ACC_F.AZ_WHL_FR",
    "wheel_rl=-WHEEL_ACC_R.AZ_WHL_RL", "wheel_rr=WHEEL_ACC_R.AZ_WHL_RR"] + [
    f"ride_{c.lower()}=RIDE_LEVEL.LEVEL_{c}" for c in CORNERS]


def write_foreign_log(path: Path, seconds: float, rate_hz: float, seed: int = 1) -> int:
    db = cantools.database.load_file(DBC)
    rng = np.random.default_rng(seed)
    n = int(seconds * rate_hz)
    body = 1.0 + 0.05 * rng.standard_normal((n, 4))
    wheel = 1.0 + 0.8 * rng.standard_normal((n, 4))
    slow_every = int(rate_hz // 50)
    count = 0
    with can.Logger(path) as log:
        def send(t: float, name: str, values: dict) -> None:
            nonlocal count
            msg = db.get_message_by_name(name)
            log.on_message_received(can.Message(
                timestamp=t + rng.uniform(0, 0.0005), arbitration_id=msg.frame_id,
                is_extended_id=msg.is_extended_frame, data=db.encode_message(name, values)))
            count += 1

        for i in range(n):
            t = 100.0 + i / rate_hz
            send(t, "BODY_ACC", {f"AZ_{c}": body[i, k] for k, c in enumerate(CORNERS)})
            send(t + 0.0001, "WHEEL_ACC_F", {"ALIVE": i % 256, "AZ_WHL_FL": wheel[i, 0],
                                             "AZ_WHL_FR": wheel[i, 1]})
            send(t + 0.0002, "WHEEL_ACC_R", {"AZ_WHL_RL": -wheel[i, 2],
                                             "AZ_WHL_RR": wheel[i, 3]})
            if i % slow_every == 0:
                send(t + 0.0003, "ESP_SPEED", {"VEH_SPEED": 80.0, "VEH_SPEED_QF": 3})
                send(t + 0.0003, "RIDE_LEVEL", {f"LEVEL_{c}": 5.0 for c in CORNERS})
            if i % int(rate_hz // 2) == 0:
                send(t + 0.0004, "CLIMATE", {"CABIN_TEMP": 21.0})
    return count


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=600.0)
    parser.add_argument("--rate-hz", type=float, default=200.0, choices=(200.0, 1000.0))
    parser.add_argument("--suffix", default=".blf", choices=(".blf", ".asc", ".log"))
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    db = cantools.database.load_file(DBC)
    sources = parse_signal_map(SIGNALS)
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / f"car{args.suffix}"
        t = time.perf_counter()
        frames_in = write_foreign_log(src, args.seconds, args.rate_hz)
        print(f"wrote {frames_in} frames ({src.stat().st_size / 1e6:.1f} MB {args.suffix}) in "
              f"{time.perf_counter() - t:.1f} s")
        best = float("inf")
        for _ in range(args.repeat):
            t = time.perf_counter()
            result = import_log(src, db, sources)
            frames_out = write_candump(result.samples, Path(tmp) / "out.log",
                                       present=result.present)
            best = min(best, time.perf_counter() - t)
        print(f"import-log: {frames_in} frames in, {len(result.samples.time_s)} ticks, "
              f"{frames_out} frames out, best of {args.repeat}: {best:.2f} s = "
              f"{frames_in / best:,.0f} frames in per s, "
              f"{args.seconds / best:.0f}x real time")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
