"""AUTOSAR E2E profile 2 for the Shockbench frames (table-driven CRC-8H2F).

Layout (every frame in dbc/shockbench.dbc): byte 0 is the CRC, the low nibble of byte 1 is
the alive counter (0..15, +1 per frame). The CRC covers bytes 1..n-1 followed by the data ID;
the data ID for counter k is ``(E2E_DataID + k) mod 256`` (the DBC's data-ID list).

`protect` is the sender side; `E2EReceiver` is the per-stream receiver state, modelled on
AUTOSAR E2E_P02Check and reporting the mapped statuses of E2E_P02MapStatusToSM.

The CRC is CRC-8H2F (AUTOSAR SWS CRC Library: polynomial 0x2F, init 0xFF, xor-out 0xFF,
not reflected), byte-wise through a 256-entry table: the same value as cantools'
`compute_profile2_crc` (tests/test_e2e.py compares them on random payloads), at a fraction of
its cost (crccheck processes bit by bit in Python, ~10 us a frame).
"""

from __future__ import annotations

import enum
from functools import cache

from dbc import load_database

COUNTER_MODULO = 16
CRC8H2F_POLY = 0x2F


def _crc8h2f_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ CRC8H2F_POLY) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return tuple(table)


CRC8H2F_TABLE = _crc8h2f_table()


def crc8h2f(data: bytes | bytearray, start: int = 0) -> int:
    """CRC-8H2F (AUTOSAR) of data[start:]."""
    table = CRC8H2F_TABLE
    crc = 0xFF
    for k in range(start, len(data)):
        crc = table[crc ^ data[k]]
    return crc ^ 0xFF


def profile2_crc(payload: bytes | bytearray, data_id_byte: int) -> int:
    """Profile 2 CRC: CRC-8H2F over payload[1:] followed by the data ID byte."""
    table = CRC8H2F_TABLE
    crc = 0xFF
    for k in range(1, len(payload)):
        crc = table[crc ^ payload[k]]
    return table[crc ^ data_id_byte] ^ 0xFF


class E2EStatus(enum.Enum):
    """Result of one receiver check (AUTOSAR E2E_PCheckStatusType)."""

    OK = "OK"  # CRC good, counter +1 (or +2..+max_delta: some frames lost, still OK)
    REPEATED = "REPEATED"  # CRC good, same counter as the last valid frame
    WRONGSEQUENCE = "WRONGSEQUENCE"  # CRC good, counter jumped further than allowed
    ERROR = "ERROR"  # CRC wrong (or frame too short)
    NONEWDATA = "NONEWDATA"  # no frame was received for this check


@cache
def data_id_base(message_name: str) -> int:
    """The message's E2E_DataID attribute; ValueError if it is not E2E profile 2."""
    try:
        message = load_database().get_message_by_name(message_name)
    except KeyError:
        raise ValueError(f"unknown message {message_name!r}") from None
    attributes = message.dbc.attributes if message.dbc else {}
    profile = attributes.get("E2E_Profile")
    if profile is None or profile.value != 2 or "E2E_DataID" not in attributes:
        raise ValueError(f"message {message_name} is not E2E profile 2 protected")
    return int(attributes["E2E_DataID"].value)


@cache
def data_ids(message_name: str) -> tuple[int, ...]:
    """The 16 data IDs of `message_name`, indexed by alive counter."""
    base = data_id_base(message_name)
    return tuple((base + k) % 256 for k in range(COUNTER_MODULO))


def data_id(message_name: str, counter: int) -> int:
    """Data ID used with alive counter `counter` (0..15)."""
    if not 0 <= counter < COUNTER_MODULO:
        raise ValueError(f"E2E counter {counter} out of range 0..15")
    return (data_id_base(message_name) + counter) % 256


def counter_of(payload: bytes | bytearray) -> int:
    """The alive counter carried in a payload."""
    return payload[1] & 0x0F


def crc_of(message_name: str, payload: bytes | bytearray) -> int:
    """CRC-8H2F of bytes 1..n-1 and the data ID selected by the payload's own counter."""
    if len(payload) < 2:
        raise ValueError(f"{message_name}: E2E profile 2 needs at least 2 bytes")
    return profile2_crc(payload, data_ids(message_name)[payload[1] & 0x0F])


def protect(message_name: str, payload: bytes | bytearray, counter: int) -> bytes:
    """Payload with `counter` in byte 1's low nibble and the profile 2 CRC in byte 0."""
    if not 0 <= counter < COUNTER_MODULO:
        raise ValueError(f"E2E counter {counter} out of range 0..15")
    if len(payload) < 2:
        raise ValueError(f"{message_name}: E2E profile 2 needs at least 2 bytes")
    out = bytearray(payload)
    out[1] = (out[1] & 0xF0) | counter
    out[0] = crc_of(message_name, out)
    return bytes(out)


def crc_ok(message_name: str, payload: bytes | bytearray) -> bool:
    """True if byte 0 holds the right CRC for the rest of the payload."""
    return len(payload) >= 2 and payload[0] == profile2_crc(
        payload, data_ids(message_name)[payload[1] & 0x0F])


class E2ESender:
    """Alive counter of one transmitted stream: 0, 1, ..., 15, 0, ..."""

    def __init__(self, message_name: str, first_counter: int = 0) -> None:
        data_id_base(message_name)  # validates the message
        self.message_name = message_name
        self.counter = first_counter % COUNTER_MODULO

    def protect(self, payload: bytes | bytearray) -> bytes:
        out = protect(self.message_name, payload, self.counter)
        self.counter = (self.counter + 1) % COUNTER_MODULO
        return out


class E2EReceiver:
    """Receiver state of one stream (AUTOSAR E2E_P02Check, simplified).

    `max_delta_counter` is the largest accepted counter step: 1 means every lost frame is
    reported as WRONGSEQUENCE; with a larger value, steps of 2..max_delta are OK and the
    frames skipped are added to `lost_frames`. After WRONGSEQUENCE the receiver resynchronises
    on the received counter. A CRC error leaves the state unchanged.
    """

    def __init__(self, message_name: str, max_delta_counter: int = 1) -> None:
        if not 1 <= max_delta_counter < COUNTER_MODULO:
            raise ValueError(f"max_delta_counter {max_delta_counter} out of range 1..15")
        self._data_ids = data_ids(message_name)  # validates the message
        self.message_name = message_name
        self.max_delta_counter = max_delta_counter
        self.last_valid_counter: int | None = None
        self.lost_frames = 0
        self._ok = 0  # OK counted apart: hashing an Enum member runs Python code
        self._not_ok: dict[E2EStatus, int] = {status: 0 for status in E2EStatus}

    @property
    def counts(self) -> dict[E2EStatus, int]:
        """Checks so far per status (a snapshot)."""
        out = dict(self._not_ok)
        out[E2EStatus.OK] += self._ok
        return out

    def check(self, payload: bytes | bytearray | None) -> E2EStatus:
        """Check the next received payload (None: nothing arrived this cycle)."""
        status = self._check(payload)
        if status is E2EStatus.OK:
            self._ok += 1
        else:
            self._not_ok[status] += 1
        return status

    def _check(self, payload: bytes | bytearray | None) -> E2EStatus:
        if payload is None:
            return E2EStatus.NONEWDATA
        if len(payload) < 2:
            return E2EStatus.ERROR
        counter = payload[1] & 0x0F
        if payload[0] != profile2_crc(payload, self._data_ids[counter]):
            return E2EStatus.ERROR
        last = self.last_valid_counter
        self.last_valid_counter = counter
        if last is None:
            return E2EStatus.OK  # first data: accepted (E2E_P02STATUS_INITIAL)
        delta = (counter - last) % COUNTER_MODULO
        if delta == 0:
            return E2EStatus.REPEATED
        if delta <= self.max_delta_counter:
            self.lost_frames += delta - 1
            return E2EStatus.OK
        return E2EStatus.WRONGSEQUENCE
