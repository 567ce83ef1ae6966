"""Frames <-> raw signal values, through cantools, with E2E profile 2 applied.

Everything here works on raw integers (``scaling=False``): the DBC factors are powers of two,
so a raw value is the Q-format value the ECU works with.
"""

from __future__ import annotations

from functools import cache, lru_cache
from typing import NamedTuple

import can
from cantools.database.can import Message as DbcMessage

from dbc import e2e, load_database


class FrameError(ValueError):
    """A received frame that cannot be used; the message names what was wrong."""


class UnknownFrameError(FrameError):
    """Arbitration id not in the DBC."""


class FrameLengthError(FrameError):
    """Data length differs from the DBC's."""


class E2ECrcError(FrameError):
    """E2E profile 2 CRC mismatch."""


class E2ECounterError(FrameError):
    """E2E alive counter repeated or out of sequence."""


class Decoded(NamedTuple):
    name: str
    signals: dict[str, int]


@cache
def damper_state_names() -> dict[int, str]:
    """The DBC's names of the DAMPER_STATUS STATE values (0 "INIT" ... 7 "NO_VERDICT_LOAD")."""
    choices = message("DAMPER_STATUS_FL").get_signal_by_name("STATE").choices
    return {int(k): str(v) for k, v in (choices or {}).items()}


@cache
def message(name: str) -> DbcMessage:
    """The DBC message `name` (KeyError names it if unknown)."""
    try:
        return load_database().get_message_by_name(name)
    except KeyError:
        raise KeyError(f"message {name!r} is not in the DBC") from None


@cache
def message_by_id(arbitration_id: int) -> DbcMessage:
    try:
        return load_database().get_message_by_frame_id(arbitration_id)
    except KeyError:
        raise UnknownFrameError(f"frame id 0x{arbitration_id:03X} is not in the DBC") from None


def encode_payload(name: str, signals: dict[str, int], counter: int) -> bytes:
    """E2E-protected payload of `name` from raw signal values (CRC and COUNTER filled in)."""
    msg = message(name)
    raw = {"CRC": 0, **signals, "COUNTER": counter}
    data = msg.encode(raw, scaling=False)
    return e2e.protect(name, data, counter)


def encode(name: str, signals: dict[str, int], counter: int, timestamp: float = 0.0,
           memo: bool = False) -> can.Message:
    """A python-can message of `name`, E2E-protected with alive counter `counter`.

    memo=True remembers the cantools encoding of recent signal sets (the counter and CRC
    are applied afterwards, so the bytes are the same): for streams that repeat their
    values, such as the ECU's DTC reports; pointless where every frame differs.
    """
    msg = message(name)
    if memo:
        data = e2e.protect(name, _encode_memo(name, tuple(signals.items())), counter)
    else:
        data = encode_payload(name, signals, counter)
    return can.Message(
        timestamp=timestamp,
        arbitration_id=msg.frame_id,
        is_extended_id=msg.is_extended_frame,
        is_rx=False,  # encoded here = transmitted by this node
        data=data,
    )


@lru_cache(maxsize=1024)
def _encode_memo(name: str, signals: tuple[tuple[str, int], ...]) -> bytes:
    """cantools' strict encoding with CRC and COUNTER 0 (an EncodeError is not cached)."""
    return message(name).encode({"CRC": 0, **dict(signals), "COUNTER": 0}, scaling=False)


def check_shape(frame: can.Message) -> DbcMessage:
    """The DBC message for `frame`; UnknownFrameError / FrameLengthError if it does not fit."""
    if frame.is_error_frame or frame.is_remote_frame:
        raise UnknownFrameError(f"frame id 0x{frame.arbitration_id:03X}: not a data frame")
    msg = message_by_id(frame.arbitration_id)
    if frame.dlc != msg.length or len(frame.data) != msg.length:
        raise FrameLengthError(
            f"{msg.name} (0x{msg.frame_id:03X}): {len(frame.data)} data bytes, "
            f"DBC says {msg.length}"
        )
    return msg


def decode(frame: can.Message, check_crc: bool = True) -> Decoded:
    """Raw signal values of `frame`; FrameError subclasses on bad id, length or CRC."""
    if frame.is_error_frame or frame.is_remote_frame:
        check_shape(frame)  # raises
    msg = message_by_id(frame.arbitration_id)
    data = frame.data
    if frame.dlc != msg.length or len(data) != msg.length:
        check_shape(frame)  # raises
    if check_crc and not e2e.crc_ok(msg.name, data):
        raise E2ECrcError(
            f"{msg.name} (0x{msg.frame_id:03X}): E2E CRC mismatch "
            f"(got 0x{frame.data[0]:02X}, expected 0x{e2e.crc_of(msg.name, frame.data):02X})"
        )
    signals = msg.decode_simple(bytes(data), decode_choices=False, scaling=False)
    assert isinstance(signals, dict)
    if not _all_integer(msg):
        signals = {k: int(v) for k, v in signals.items()}  # type: ignore[arg-type]
    return Decoded(msg.name, signals)  # type: ignore[arg-type]


@cache
def _all_integer(msg: DbcMessage) -> bool:
    """True if cantools' raw decode of `msg` gives ints only (no float signals)."""
    return not any(s.is_float for s in msg.signals)
