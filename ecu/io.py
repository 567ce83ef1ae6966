"""The ECU's frame boundary: decode received frames to raw ints, encode its own frames.

Decoding uses cantools with ``scaling=False, decode_choices=False`` (raw integers = the Q
values the core works with). A frame that cannot be used raises a named `FrameError`
(unknown id, wrong length, E2E CRC error, E2E counter repeated or out of sequence).
"""

from __future__ import annotations

from typing import NamedTuple

import can

from dbc import CORNERS, accel_message_name, codec
from dbc.codec import (
    E2ECounterError,
    E2ECrcError,
    FrameError,
    FrameLengthError,
    UnknownFrameError,
)
from dbc.e2e import E2EReceiver, E2ESender, E2EStatus

__all__ = [
    "AccelSample", "E2ECounterError", "E2ECrcError", "FrameError", "FrameLengthError",
    "RideHeightFrame", "UnknownFrameError", "Receivers", "Senders", "decode_accel",
    "decode_operation_cycle", "decode_ride_height", "decode_ride_height_frame", "decode_speed",
    "encode_damper_status", "encode_dtc_report", "ride_usable",
]

ACCEL_IDS: dict[int, int] = {
    codec.message(accel_message_name(c)).frame_id: i for i, c in enumerate(CORNERS)
}
SPEED_ID = codec.message("VEHICLE_SPEED").frame_id
CYCLE_ID = codec.message("OPERATION_CYCLE").frame_id
RIDE_ID = codec.message("RIDE_HEIGHT").frame_id
RIDE_SIGNALS = tuple(f"RIDE_HEIGHT_{c}" for c in CORNERS)
RIDE_RAW_LIMITS = (-2048, 2047)  # 12-bit signed: a value at a limit is a saturated sensor
RX_IDS = frozenset((*ACCEL_IDS, RIDE_ID, SPEED_ID, CYCLE_ID))
TX_IDS = frozenset(codec.message(n).frame_id
                   for n in (*(f"DAMPER_STATUS_{c}" for c in CORNERS), "DTC_REPORT"))
# Receive-side counter tolerance: up to 2 lost frames in a row still give OK (the lost
# samples show up as missing SAMPLE_TICKs); more is WRONGSEQUENCE.
MAX_DELTA_COUNTER = 3


class AccelSample(NamedTuple):
    corner: int  # 0..3 = FL FR RL RR
    sample_tick_raw: int  # SAMPLE_TICK, mod 65536
    body_q4_11: int
    wheel_q4_11: int
    sensor_status: int


class RideHeightFrame(NamedTuple):
    heights_s12: tuple[int, int, int, int]  # raw 0.05 mm, + = compressed, FL FR RL RR
    sensor_status: int  # SENSOR_STATUS: 0 ok


class OperationCycle(NamedTuple):
    ignition: bool
    cycle_number: int


class Receivers:
    """One E2E receiver state per received stream."""

    def __init__(self, max_delta_counter: int = MAX_DELTA_COUNTER) -> None:
        names = [accel_message_name(c) for c in CORNERS] + [
            "RIDE_HEIGHT", "VEHICLE_SPEED", "OPERATION_CYCLE"]
        self.by_id = {
            codec.message(n).frame_id: E2EReceiver(n, max_delta_counter) for n in names
        }


def _checked(msg: can.Message, receivers: Receivers | None) -> codec.Decoded:
    """Decode `msg`, then run its stream's E2E receiver (if given); FrameError on failure."""
    rx = receivers.by_id.get(msg.arbitration_id) if receivers is not None else None
    decoded = codec.decode(msg, check_crc=rx is None)
    if rx is not None:
        status = rx.check(msg.data)
        if status is E2EStatus.OK:
            return decoded
        if status is E2EStatus.ERROR:
            raise E2ECrcError(f"{decoded.name} (0x{msg.arbitration_id:03X}): E2E CRC mismatch")
        if status is E2EStatus.REPEATED:
            raise E2ECounterError(
                f"{decoded.name}: counter {decoded.signals['COUNTER']} repeated")
        if status is E2EStatus.WRONGSEQUENCE:
            raise E2ECounterError(
                f"{decoded.name}: counter jumped to {decoded.signals['COUNTER']}")
        assert status is E2EStatus.OK, status
    return decoded


def _expect(msg: can.Message, ids: object, what: str) -> None:
    if msg.arbitration_id not in ids:  # type: ignore[operator]
        raise UnknownFrameError(f"frame id 0x{msg.arbitration_id:03X} is not {what}")


def decode_accel(msg: can.Message, receivers: Receivers | None = None) -> AccelSample:
    """An ACCEL_<C> frame as raw counts (Q4.11 g)."""
    corner = ACCEL_IDS.get(msg.arbitration_id)
    if corner is None:
        raise UnknownFrameError(f"frame id 0x{msg.arbitration_id:03X} is not an ACCEL_<C> frame")
    s = _checked(msg, receivers).signals
    return AccelSample(corner, s["SAMPLE_TICK"], s["BODY_ACCEL"], s["WHEEL_ACCEL"],
                       s["SENSOR_STATUS"])


def decode_speed(msg: can.Message, receivers: Receivers | None = None) -> int:
    """VEHICLE_SPEED raw value (Q9.7 km/h)."""
    _expect(msg, (SPEED_ID,), "VEHICLE_SPEED")
    return _checked(msg, receivers).signals["SPEED"]


def ride_usable(frame: RideHeightFrame) -> tuple[bool, bool, bool, bool]:
    """Per corner: a value the node passes to the core as fresh (SENSOR_STATUS 0 and not at
    a 12-bit limit, where the sensor saturated)."""
    lo, hi = RIDE_RAW_LIMITS
    ok = frame.sensor_status == 0
    a, b, c, d = (ok and lo < v < hi for v in frame.heights_s12)
    return a, b, c, d


def decode_ride_height_frame(msg: can.Message, receivers: Receivers | None = None
                             ) -> RideHeightFrame:
    """RIDE_HEIGHT as raw s12 values (0.05 mm) and its SENSOR_STATUS."""
    _expect(msg, (RIDE_ID,), "RIDE_HEIGHT")
    s = _checked(msg, receivers).signals
    a, b, c, d = (s[name] for name in RIDE_SIGNALS)
    return RideHeightFrame((a, b, c, d), s["SENSOR_STATUS"])


def decode_ride_height(msg: can.Message, receivers: Receivers | None = None
                       ) -> tuple[int, int, int, int]:
    """RIDE_HEIGHT raw s12 values (0.05 mm, + = compressed), FL FR RL RR."""
    return decode_ride_height_frame(msg, receivers).heights_s12


def decode_operation_cycle(msg: can.Message, receivers: Receivers | None = None) -> OperationCycle:
    _expect(msg, (CYCLE_ID,), "OPERATION_CYCLE")
    s = _checked(msg, receivers).signals
    return OperationCycle(bool(s["IGNITION"]), s["CYCLE_NUMBER"])


class Senders:
    """Alive counters of the ECU's transmitted streams."""

    def __init__(self) -> None:
        names = [f"DAMPER_STATUS_{c}" for c in CORNERS] + ["DTC_REPORT"]
        self.by_name = {n: E2ESender(n) for n in names}

    def next_counter(self, name: str) -> int:
        sender = self.by_name[name]
        counter = sender.counter
        sender.counter = (counter + 1) % 16
        return counter


def encode_damper_status(
    corner: int, status: object, senders: Senders, timestamp: float = 0.0
) -> can.Message:
    """DAMPER_STATUS_<C> from an ecu.core CornerStatus (raw ints, saturated to the fields)."""
    name = f"DAMPER_STATUS_{CORNERS[corner]}"
    signals = {
        "STATE": _field(status.state, 4),  # type: ignore[attr-defined]
        "HEALTH": _field(status.health_q15, 16),  # type: ignore[attr-defined]
        "CONFIDENCE": _field(status.confidence_halfpct, 8),  # type: ignore[attr-defined]
        "SATURATION_COUNT": _field(status.saturation_count, 8),  # type: ignore[attr-defined]
        "VREL_RMS": _field(status.vrel_rms_q6_mmps, 16),  # type: ignore[attr-defined]
    }
    return codec.encode(name, signals, senders.next_counter(name), timestamp, memo=True)


def encode_dtc_report(
    index: int, code: int, status: int, total: int, amber_lamp: bool, senders: Senders,
    timestamp: float = 0.0,
) -> can.Message:
    signals = {
        "AMBER_LAMP": int(bool(amber_lamp)),
        "DTC_INDEX": _field(index, 8),
        "DTC_CODE": _field(code, 24),
        "DTC_STATUS": _field(status, 8),
        "DTC_TOTAL": _field(total, 8),
    }
    return codec.encode("DTC_REPORT", signals, senders.next_counter("DTC_REPORT"), timestamp,
                        memo=True)


def _field(value: int, bits: int) -> int:
    """Clamp to an unsigned field of `bits` (the core's values are already in range)."""
    top = (1 << bits) - 1
    return top if value > top else (0 if value < 0 else int(value))
