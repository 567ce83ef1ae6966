"""Pacing jitter of `shockbench plant`: how late each tick's frames leave against their
absolute deadline (start + sample_time / speedup), with the simulation running on the
producer thread as in the real command.

    python benchmarks/bench_pacing.py [--duration-s 20] [--speedup 1] [--bus virtual|loopback]

`--bus loopback` sends over the python-can-remote loopback bus (an in-process server thread,
one receiving client draining it) instead of python-can's in-process virtual bus.
"""

from __future__ import annotations

import argparse
import json
import threading
import time

import can

from dbc import bus as canbus
from plant import sim
from plant.scenario import Scenario
from tools import cmd_plant


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration-s", type=float, default=20.0)
    ap.add_argument("--speedup", type=float, default=1.0)
    ap.add_argument("--chunk-s", type=float, default=cmd_plant.CHUNK_S)
    ap.add_argument("--bus", choices=("virtual", "loopback"), default="virtual")
    args = ap.parse_args()
    cmd_plant.CHUNK_S = args.chunk_s

    server = None
    if args.bus == "virtual":
        tx = can.Bus(interface="virtual", channel="bench-pacing")
        rx = can.Bus(interface="virtual", channel="bench-pacing")
    else:
        port = canbus.free_port()
        server = canbus.start_server_thread(port)
        ns = argparse.Namespace(interface="remote", channel=canbus.default_url(port))
        tx = canbus.open_bus(ns, tx_only=True, autostart=False)
        rx = canbus.open_bus(ns, autostart=False)
    received = 0
    stop_rx = threading.Event()

    def drain() -> None:
        nonlocal received
        while not stop_rx.is_set():
            if rx.recv(0.1) is not None:
                received += 1

    drainer = threading.Thread(target=drain, daemon=True)
    drainer.start()
    scenario = Scenario(road_class="C", speed_kph=80.0, duration_s=args.duration_s,
                        health={"fl": 0.7})
    next(sim.iter_chunks(scenario.with_(duration_s=0.1), 0.1))  # JIT warm-up
    groups = cmd_plant.prefetch(cmd_plant.tick_groups(sim.iter_chunks(scenario, args.chunk_s)),
                                threading.Event())
    stats = cmd_plant.pace(groups, tx.send, args.speedup, threading.Event())
    groups.close()
    time.sleep(0.5)
    stop_rx.set()
    drainer.join(2)
    for b in (tx, rx):
        canbus.shutdown_quietly(b)
    if server is not None:
        canbus.stop_server(server)
    out = {"bus": args.bus, "speedup": args.speedup, "chunk_s": args.chunk_s,
           "duration_s": args.duration_s, "frames_received": received, **stats.summary()}
    print(json.dumps(out))
    print(f"pacing over {stats.ticks} ticks at speedup {args.speedup:g} ({args.bus} bus): "
          f"lateness p50 {out['lateness_p50_ms']:.3f} ms, p99 {out['lateness_p99_ms']:.3f} ms, "
          f"max {out['lateness_max_ms']:.3f} ms; {received}/{stats.frames} frames received")


if __name__ == "__main__":
    main()
