"""Frames per second the loopback bus carries from one process to another.

    python benchmarks/bench_bus.py [--frames 20000] [--receivers 1]

Starts `shockbench bus` (python-can-remote server on python-can's virtual bus) on a free
127.0.0.1 port, a sender process that sends ACCEL-sized 8-byte frames as fast as it can, and
`--receivers` receiving clients (this process receives on the first, the others are drained
by threads); prints the rate from the first to the last frame received and checks that every
frame arrived in order.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import threading
import time
from pathlib import Path

from dbc import bus as canbus
from tools.cmd_bench import SHOCKBENCH_CMD

REPO = Path(__file__).resolve().parents[1]
SENDER = """
import sys, can
from dbc import bus as canbus
import argparse
n = int(sys.argv[1])
bus = canbus.open_bus(argparse.Namespace(interface="remote", channel=sys.argv[2]),
                      autostart=False, tx_only=True)
for i in range(n):
    bus.send(can.Message(arbitration_id=0x100, is_extended_id=False,
                         data=i.to_bytes(4, "little") + bytes(4)))
canbus.shutdown_quietly(bus)
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=20000)
    ap.add_argument("--receivers", type=int, default=1)
    args = ap.parse_args()
    port = canbus.free_port()
    url = canbus.default_url(port)
    server = subprocess.Popen([*SHOCKBENCH_CMD, "bus", "--port", str(port)], cwd=REPO,
                              stdout=subprocess.DEVNULL)
    sender = None
    buses = []
    try:
        canbus.wait_listening(port, 20)
        ns = argparse.Namespace(interface="remote", channel=url)
        buses = [canbus.open_bus(ns, autostart=False) for _ in range(args.receivers)]
        stop = threading.Event()
        extra_counts = [0] * len(buses)

        def drain(k: int) -> None:
            while not stop.is_set():
                if buses[k].recv(0.1) is not None:
                    extra_counts[k] += 1

        threads = [threading.Thread(target=drain, args=(k,), daemon=True)
                   for k in range(1, len(buses))]
        for t in threads:
            t.start()
        sender = subprocess.Popen([sys.executable, "-c", SENDER, str(args.frames), url],
                                  cwd=REPO)
        rx = buses[0]
        first = rx.recv(30)
        assert first is not None, "no frame arrived"
        t0 = time.perf_counter()
        expected = 1
        in_order = int.from_bytes(first.data[:4], "little") == 0
        while expected < args.frames:
            msg = rx.recv(10)
            if msg is None:
                break
            in_order &= int.from_bytes(msg.data[:4], "little") == expected
            expected += 1
        elapsed = time.perf_counter() - t0
        sender.wait(30)
        time.sleep(0.3)
        stop.set()
        for t in threads:
            t.join(2)
        rate = (expected - 1) / elapsed if elapsed > 0 else float("nan")
        out = {"frames_sent": args.frames, "frames_received": expected, "in_order": in_order,
               "receivers": args.receivers, "others_received": extra_counts[1:],
               "seconds": round(elapsed, 3), "frames_per_s": round(rate)}
        print(json.dumps(out))
        print(f"loopback bus, 1 sender process -> {args.receivers} receiver(s): "
              f"{rate:.0f} frames/s ({expected}/{args.frames} received, in order: {in_order}); "
              f"the bench needs {4 * 200 + 50 + 10} frames/s per unit of --speedup")
    finally:
        for b in buses:
            canbus.shutdown_quietly(b)
        for proc in (sender, server):
            if proc is not None and proc.poll() is None:
                proc.terminate()
                proc.wait(10)


if __name__ == "__main__":
    main()
