"""`shockbench plant`: simulate a scenario and send its frames on the bus in real time.

The scenario options are `shockbench simulate`'s. The simulation runs in chunks
(plant.sim.iter_chunks) on a producer thread, a little ahead of the bus; the main thread sends
each tick's frames at an absolute deadline, start + sample_time / speedup, so timing errors do
not accumulate (a late tick is sent at once and the schedule is kept). --speedup 0 sends as
fast as the bus takes the frames. At the end an OPERATION_CYCLE with IGNITION off is sent.
"""

from __future__ import annotations

import argparse
import json
import queue
import sys
import threading
import time
from collections.abc import Callable, Generator, Iterable, Iterator
from typing import Any, NamedTuple

import can
import numpy as np

from dbc import bus as canbus
from plant import frames
from tools.cli import CliError
from tools.cmd_simulate import add_scenario_arguments, scenario_from_args
from tools.signals import stop_on_signals

CHUNK_S = 1.0
PREFETCH_CHUNKS = 3

TickGroup = tuple[float, list[can.Message]]  # sample time, the frames of one tick


class PacingStats(NamedTuple):
    """Send lateness of each tick against its deadline, s (>= 0 up to clock resolution)."""

    ticks: int
    frames: int
    wall_s: float
    lateness_s: np.ndarray

    def percentile_ms(self, q: float) -> float:
        return float(np.percentile(self.lateness_s, q) * 1e3) if self.ticks else 0.0

    def summary(self) -> dict[str, float]:
        return {
            "ticks": self.ticks,
            "frames": self.frames,
            "wall_s": round(self.wall_s, 3),
            "lateness_p50_ms": round(self.percentile_ms(50), 3),
            "lateness_p99_ms": round(self.percentile_ms(99), 3),
            "lateness_max_ms": round(float(self.lateness_s.max() * 1e3) if self.ticks else 0.0, 3),
        }


def tick_groups(chunks: Iterable[Any]) -> Iterator[TickGroup]:
    """Frames of consecutive result chunks, grouped per sample tick."""
    tick0 = 0
    for chunk in chunks:
        group: list[can.Message] = []
        t_s = 0.0
        for msg in frames.iter_frames(chunk, start_tick=tick0):
            if group and msg.timestamp != t_s:
                yield t_s, group
                group = []
            t_s = msg.timestamp
            group.append(msg)
        if group:
            yield t_s, group
        tick0 += len(chunk.time_s)


def prefetch(
    groups: Iterator[TickGroup], stop: threading.Event
) -> Generator[TickGroup, None, None]:
    """Run `groups` on a producer thread, a few chunks ahead; re-raises its errors here."""
    q: queue.Queue[Any] = queue.Queue(maxsize=int(PREFETCH_CHUNKS * CHUNK_S * 200))
    done = object()

    def produce() -> None:
        try:
            for item in groups:
                while not stop.is_set():
                    try:
                        q.put(item, timeout=0.1)
                        break
                    except queue.Full:
                        pass
                if stop.is_set():
                    return
            q.put(done)
        except BaseException as err:  # handed to the consumer
            q.put(err)

    thread = threading.Thread(target=produce, daemon=True, name="plant-producer")
    thread.start()
    try:
        while True:
            item = q.get()
            if item is done:
                return
            if isinstance(item, BaseException):
                raise item
            yield item
    finally:
        stop.set()
        thread.join(2)


def pace(
    groups: Iterable[TickGroup],
    send: Callable[[can.Message], None],
    speedup: float,
    stop: threading.Event,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> PacingStats:
    """Send each tick at start + (t - t_first) / speedup (speedup 0: no waiting)."""
    lateness: list[float] = []
    n_frames = 0
    start = clock()
    t_first: float | None = None
    for t_s, msgs in groups:
        if stop.is_set():
            break
        if t_first is None:
            t_first = t_s
            start = clock()
        if speedup > 0:
            due = start + (t_s - t_first) / speedup
            wait = due - clock()
            if wait > 0:
                sleep(wait)
            lateness.append(clock() - due)
        for msg in msgs:
            send(msg)
        n_frames += len(msgs)
    return PacingStats(len(lateness) if speedup > 0 else 0, n_frames, clock() - start,
                       np.asarray(lateness))


def add_subparser(subparsers: Any) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "plant", help="simulate a scenario and send its frames on the bus in real time",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_scenario_arguments(parser)
    parser.add_argument("--speedup", type=float, default=1.0, metavar="X",
                        help="X times real time (default 1; 0 = as fast as possible)")
    parser.add_argument("--cycle-number", type=int, default=1, metavar="N",
                        help="OPERATION_CYCLE CYCLE_NUMBER to send (default 1)")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    canbus.add_bus_arguments(parser)
    parser.set_defaults(run=run)
    return parser


def run(args: argparse.Namespace) -> int:
    from plant import sim

    if not (args.speedup >= 0 and np.isfinite(args.speedup)):
        raise CliError(f"--speedup {args.speedup:g} must be >= 0")
    if not 0 <= args.cycle_number <= 255:
        raise CliError(f"--cycle-number {args.cycle_number} out of range 0..255")
    scenario = scenario_from_args(args)
    try:
        bus = canbus.open_bus(args, tx_only=True)
    except canbus.BusError as err:
        raise CliError(str(err)) from None
    print(f"shockbench plant: {scenario.duration_s:g} s on {bus.channel_info}, "
          f"speedup {args.speedup:g}", file=sys.stderr, flush=True)
    status = 0
    stats: PacingStats | None = None
    try:
        with stop_on_signals() as stop, canbus.bus_errors(bus):
            chunks = sim.iter_chunks(scenario, CHUNK_S)
            groups = prefetch(tick_groups(chunks), threading.Event())
            try:
                stats = pace(groups, bus.send, args.speedup, stop)
            finally:
                groups.close()  # stops the producer thread
            if not stop.is_set():
                bus.send(frames.ignition_off_frame(scenario.n_samples, args.cycle_number))
            interrupted = stop.is_set()
    except canbus.BusError as err:
        print(f"shockbench plant: error: {err}", file=sys.stderr)
        status, interrupted = 1, True
    except ValueError as err:  # scenario rejected by the simulator
        raise CliError(str(err)) from None
    finally:
        canbus.shutdown_quietly(bus)
    if stats is not None:
        summary = {"frames_sent": stats.frames, "interrupted": interrupted, **stats.summary()}
        if args.json:
            print(json.dumps(summary))
        else:
            print(f"shockbench plant: sent {stats.frames} frames in {stats.wall_s:.2f} s"
                  + (" (stopped)" if interrupted else "")
                  + (f", lateness p50 {summary['lateness_p50_ms']:.2f} ms "
                     f"p99 {summary['lateness_p99_ms']:.2f} ms" if stats.ticks else ""),
                  file=sys.stderr)
    return status

