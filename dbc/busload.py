"""Worst-case bus load of the DBC's periodic traffic (classic CAN, worst-case bit stuffing).

Frame length with worst-case stuffing (Davis, Burns, Bril, Lukkien 2007, "Controller Area
Network (CAN) schedulability analysis: refuted, revisited and revised", eq. 1):

    bits = g + 8 s + 13 + floor((g + 8 s - 1) / 4)

with s data bytes and g = 34 (11-bit id) or 54 (29-bit id) bits of stuffable overhead; the 13
are the unstuffed CRC delimiter, ACK, end of frame and the 3-bit interframe space.
An 8-byte standard frame is therefore 135 bits, a 4-byte one 95.
"""

from __future__ import annotations

from typing import NamedTuple

from cantools.database.can import Database
from cantools.database.can import Message as DbcMessage

DEFAULT_DTC_TOTAL = 16  # DTC_REPORT frames per 1 s burst when the ECU's table is unknown


class MessageLoad(NamedTuple):
    name: str
    frame_id: int
    length_bytes: int
    frames_per_s: float
    bits_per_frame: int
    bits_per_s: float


class BusLoad(NamedTuple):
    bitrate_bps: int
    messages: tuple[MessageLoad, ...]

    @property
    def bits_per_s(self) -> float:
        return sum(m.bits_per_s for m in self.messages)

    @property
    def load_pct(self) -> float:
        return 100.0 * self.bits_per_s / self.bitrate_bps


def worst_case_frame_bits(length_bytes: int, extended: bool = False) -> int:
    """Bits on the wire of a classic CAN data frame, worst-case stuffing, incl. 3-bit IFS."""
    if not 0 <= length_bytes <= 8:
        raise ValueError(f"classic CAN frame length {length_bytes} out of range 0..8")
    g = 54 if extended else 34
    return g + 8 * length_bytes + 13 + (g + 8 * length_bytes - 1) // 4


def dtc_total() -> int:
    """Number of DTCs in the ECU's table (ecu.core.dtc), else DEFAULT_DTC_TOTAL."""
    try:
        from ecu.core import dtc  # noqa: PLC0415 (optional: owned by the ECU engineers)
    except ImportError:
        return DEFAULT_DTC_TOTAL
    for name in ("DTC_TOTAL", "DTC_COUNT", "N_DTC"):
        value = getattr(dtc, name, None)
        if isinstance(value, int):
            return value
    for name in ("DTC_TABLE", "DTC_CODES", "DTCS"):
        table = getattr(dtc, name, None)
        if table is not None:
            return len(table)
    return DEFAULT_DTC_TOTAL


def _frames_per_s(msg: DbcMessage, dtc_burst: int) -> float:
    if msg.name == "DTC_REPORT":
        # one frame per DTC, every DTC once per cycle (GenMsgCycleTime)
        assert msg.cycle_time
        return dtc_burst * 1000.0 / msg.cycle_time
    return 1000.0 / msg.cycle_time if msg.cycle_time else 0.0


def bus_load(db: Database, dtc_burst: int | None = None, bitrate_bps: int | None = None) -> BusLoad:
    """Worst-case load of every cyclic message in `db` (bitrate from the DBC's Baudrate)."""
    if bitrate_bps is None:
        baud = db.dbc.attributes.get("Baudrate") if db.dbc else None
        bitrate_bps = int(baud.value) if baud is not None else 500_000
    burst = dtc_total() if dtc_burst is None else dtc_burst
    loads = []
    for msg in db.messages:
        rate = _frames_per_s(msg, burst)
        bits = worst_case_frame_bits(msg.length, msg.is_extended_frame)
        loads.append(MessageLoad(msg.name, msg.frame_id, msg.length, rate, bits, rate * bits))
    return BusLoad(bitrate_bps, tuple(loads))


def format_table(load: BusLoad) -> str:
    lines = [
        f"{'message':<18} {'id':>5} {'DLC':>3} {'frames/s':>9} {'bits':>5} {'bit/s':>9}",
    ]
    for m in load.messages:
        lines.append(
            f"{m.name:<18} 0x{m.frame_id:03X} {m.length_bytes:>3} {m.frames_per_s:>9.1f} "
            f"{m.bits_per_frame:>5} {m.bits_per_s:>9.0f}"
        )
    lines.append(
        f"total {load.bits_per_s:.0f} bit/s of {load.bitrate_bps} bit/s: "
        f"worst-case bus load {load.load_pct:.2f} %"
    )
    return "\n".join(lines)
