"""Classic CAN frame length on the wire with the stuff bits it really needs, for measured load.

(`dbc.busload` gives the worst case for planning; this counts what each received frame costs.)
"""

from __future__ import annotations

import can
from can.util import len2dlc

_CRC15_POLY = 0x4599
# CRC delimiter, ACK slot, ACK delimiter, 7 EOF bits, 3 intermission bits: never stuffed.
_UNSTUFFED_TAIL_BITS = 13


def crc15_can(bits: list[int]) -> int:
    """ISO 11898-1 CRC-15 (polynomial 0x4599, init 0) over a bit sequence."""
    crc = 0
    for bit in bits:
        feedback = bit ^ (crc >> 14 & 1)
        crc = (crc << 1) & 0x7FFF
        if feedback:
            crc ^= _CRC15_POLY
    return crc


def _to_bits(value: int, width: int) -> list[int]:
    return [value >> shift & 1 for shift in range(width - 1, -1, -1)]


def stuffed_region_bits(msg: can.Message) -> list[int]:
    """SOF through CRC of a classic data or remote frame, before stuffing."""
    dlc = len2dlc(msg.dlc) if msg.is_fd else msg.dlc
    if not 0 <= dlc <= 15:
        raise ValueError(f"frame {msg.arbitration_id:#x}: DLC {dlc} out of range")
    rtr = 1 if msg.is_remote_frame else 0
    if msg.is_extended_id:
        can_id = msg.arbitration_id
        head = (
            [0]
            + _to_bits(can_id >> 18, 11)
            + [1, 1]  # SRR, IDE
            + _to_bits(can_id & 0x3FFFF, 18)
            + [rtr, 0, 0]  # RTR, r1, r0
        )
    else:
        head = [0] + _to_bits(msg.arbitration_id, 11) + [rtr, 0, 0]  # SOF id RTR IDE r0
    bits = head + _to_bits(dlc, 4)
    if not msg.is_remote_frame:
        for byte in bytes(msg.data):
            bits += _to_bits(byte, 8)
    return bits + _to_bits(crc15_can(bits), 15)


def count_stuff_bits(bits: list[int]) -> int:
    """Stuff bits a transmitter inserts: a complement after 5 equal bits (stuff bits included)."""
    stuffed = 0
    last = -1
    run = 0
    for bit in bits:
        if bit == last:
            run += 1
        else:
            last, run = bit, 1
        if run == 5:
            stuffed += 1
            last, run = 1 - bit, 1  # the stuff bit starts a new run
    return stuffed


def frame_bits(msg: can.Message) -> int:
    """Bits a classic CAN frame occupies on the bus, including stuff bits and intermission.

    CAN FD frames are counted as classic frames at the nominal rate (an underestimate of
    arbitration time, an overestimate of data time); error frames count as 0.
    """
    if msg.is_error_frame:
        return 0
    bits = stuffed_region_bits(msg)
    return len(bits) + count_stuff_bits(bits) + _UNSTUFFED_TAIL_BITS
