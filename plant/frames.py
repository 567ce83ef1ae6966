"""A simulation result as the plant's CAN frames (E2E-protected, timestamped at sample time).

Per 200 Hz sample tick k (absolute, `start_tick` + index in the result):
ACCEL_FL, ACCEL_FR, ACCEL_RL, ACCEL_RR (SAMPLE_TICK = k mod 65536, counter k mod 16; a
result of fewer corners, e.g. a quarter-car run, sends only its own);
VEHICLE_SPEED when k % 4 == 0 (20 ms); OPERATION_CYCLE with IGNITION on when k % 20 == 0
(100 ms); RIDE_HEIGHT when k % 4 == 0 (20 ms, counter (k // 4) mod 16) if the result has
ride-height counts (`ride_raw`, one per tick; corners it lacks, e.g. in a quarter-car run,
are sent as 0; no `ride_raw` or an empty one: no RIDE_HEIGHT frames). The ratios come from
the DBC's cycle times. Counters derive from k, so chunks of one run (plant.sim.iter_chunks)
continue each stream seamlessly.
"""

from __future__ import annotations

from collections.abc import Iterator
from os import PathLike
from pathlib import Path
from typing import Any, Protocol

import can
import numpy as np

from dbc import CORNERS, accel_message_name, codec

SPEED_MESSAGE = "VEHICLE_SPEED"
CYCLE_MESSAGE = "OPERATION_CYCLE"
RIDE_MESSAGE = "RIDE_HEIGHT"
TICK_MODULO = 65536


class FrameSource(Protocol):
    """What iter_frames needs of plant.sim.SimResult (`ride_raw`, if present, too)."""

    time_s: Any
    speed_kph: Any
    corners: tuple[str, ...]
    body_raw: Any
    wheel_raw: Any


def ticks_per_frame(message_name: str) -> int:
    """Sample ticks between two frames of `message_name` (its cycle / the ACCEL cycle)."""
    accel_ms = codec.message("ACCEL_FL").cycle_time
    cycle_ms = codec.message(message_name).cycle_time
    assert accel_ms and cycle_ms and cycle_ms % accel_ms == 0
    return cycle_ms // accel_ms


def speed_raw(speed_kph: float) -> int:
    """VEHICLE_SPEED raw value: km/h * 128 rounded, clipped to the 16-bit field."""
    return int(min(max(round(float(speed_kph) * 128.0), 0), 0xFFFF))


def iter_frames(
    result: FrameSource, start_tick: int = 0, cycle_number: int = 1
) -> Iterator[can.Message]:
    """Every frame of `result` in transmission order (see the module docstring)."""
    if start_tick < 0:
        raise ValueError(f"start_tick {start_tick} must be >= 0")
    present = [c for c in CORNERS if c.lower() in result.corners]
    if not present:
        raise ValueError(f"result has none of the corners {', '.join(CORNERS)}")
    speed_every = ticks_per_frame(SPEED_MESSAGE)
    cycle_every = ticks_per_frame(CYCLE_MESSAGE)
    ride_every = ticks_per_frame(RIDE_MESSAGE)
    ride_raw = getattr(result, "ride_raw", None) or {}
    ride = [np.asarray(ride_raw[c.lower()]).tolist() if c.lower() in ride_raw else None
            for c in CORNERS]
    have_ride = any(r is not None for r in ride)
    time_s = np.asarray(result.time_s, dtype=float)
    speed_kph = np.asarray(result.speed_kph, dtype=float)
    corners = [(accel_message_name(c), c.lower()) for c in present]
    body = {c: np.asarray(result.body_raw[c]).tolist() for _, c in corners}
    wheel = {c: np.asarray(result.wheel_raw[c]).tolist() for _, c in corners}
    for i, t in enumerate(time_s.tolist()):
        tick = start_tick + i
        counter = tick % 16
        for name, c in corners:
            signals = {
                "SENSOR_STATUS": 0,
                "BODY_ACCEL": int(body[c][i]),
                "WHEEL_ACCEL": int(wheel[c][i]),
                "SAMPLE_TICK": tick % TICK_MODULO,
            }
            yield codec.encode(name, signals, counter, timestamp=t)
        if tick % speed_every == 0:
            signals = {"SPEED": speed_raw(speed_kph[i])}
            yield codec.encode(SPEED_MESSAGE, signals, (tick // speed_every) % 16, timestamp=t)
        if tick % cycle_every == 0:
            signals = {"IGNITION": 1, "CYCLE_NUMBER": cycle_number % 256}
            yield codec.encode(CYCLE_MESSAGE, signals, (tick // cycle_every) % 16, timestamp=t)
        if have_ride and tick % ride_every == 0:
            signals = {"SENSOR_STATUS": 0}
            for c, r in zip(CORNERS, ride, strict=True):
                signals[f"RIDE_HEIGHT_{c}"] = 0 if r is None else int(r[i])
            yield codec.encode(RIDE_MESSAGE, signals, (tick // ride_every) % 16, timestamp=t)


def ignition_off_frame(next_tick: int, cycle_number: int = 1) -> can.Message:
    """OPERATION_CYCLE with IGNITION off, in the slot after a run of `next_tick` ticks (the
    counter continues the run's stream; timestamp = that slot's sample time)."""
    cycle_every = ticks_per_frame(CYCLE_MESSAGE)
    slot = -(-next_tick // cycle_every)  # first cycle slot at or after next_tick
    accel_ms = codec.message("ACCEL_FL").cycle_time or 5
    signals = {"IGNITION": 0, "CYCLE_NUMBER": cycle_number % 256}
    return codec.encode(CYCLE_MESSAGE, signals, slot % 16,
                        timestamp=slot * cycle_every * accel_ms / 1000.0)


def write_log(
    result: FrameSource, path: str | PathLike[str], start_tick: int = 0, channel: str = "can0"
) -> int:
    """Write the frames through python-can's writers (.log candump, .asc, .blf, ... by
    suffix); returns the number of frames written."""
    path = Path(path)
    count = 0
    logger = can.Logger(path)
    try:
        for msg in iter_frames(result, start_tick):
            msg.channel = channel
            logger.on_message_received(msg)
            count += 1
    finally:
        logger.stop()
    return count
