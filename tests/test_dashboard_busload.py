"""Frame length on the wire with real stuff bits: CRC-15 check value, a hand-worked frame,
a constructive second stuffing implementation, and the worst-case bound of dbc.busload."""

from __future__ import annotations

import can
from hypothesis import given, settings
from hypothesis import strategies as st

from dbc.busload import worst_case_frame_bits
from tools.dashboard.busload import (
    count_stuff_bits,
    crc15_can,
    frame_bits,
    stuffed_region_bits,
)


def _bits_of(data: bytes) -> list[int]:
    return [byte >> (7 - i) & 1 for byte in data for i in range(8)]


def test_crc15_check_value() -> None:
    # CRC-15/CAN catalogue check value: crc("123456789") = 0x059E
    assert crc15_can(_bits_of(b"123456789")) == 0x059E


def test_all_dominant_frame_hand_worked() -> None:
    # id 0, DLC 0: SOF + 11 id + RTR IDE r0 + 4 DLC = 19 zeros, CRC of zeros = 0 (15 zeros):
    # 34 equal bits get a stuff bit after every 5 -> 6; 34 + 6 + 13 tail = 53 bits.
    msg = can.Message(arbitration_id=0, is_extended_id=False, data=b"")
    assert stuffed_region_bits(msg) == [0] * 34
    assert frame_bits(msg) == 53


def _stuff(bits: list[int]) -> list[int]:
    """Second implementation: build the transmitted sequence by inserting stuff bits."""
    out: list[int] = []
    for bit in bits:
        out.append(bit)
        if len(out) >= 5 and len(set(out[-5:])) == 1:
            out.append(1 - bit)
    return out


def _destuff(stuffed: list[int]) -> list[int]:
    out: list[int] = []
    run_bit, run, skip = -1, 0, False
    for bit in stuffed:
        if skip:
            assert bit != run_bit, "stuff bit must be the complement"
            run_bit, run, skip = bit, 1, False
            continue
        out.append(bit)
        run = run + 1 if bit == run_bit else 1
        run_bit = bit
        skip = run == 5
    return out


frames = st.builds(
    lambda ext, ident, data: can.Message(
        arbitration_id=ident & (0x1FFFFFFF if ext else 0x7FF), is_extended_id=ext, data=data
    ),
    st.booleans(),
    st.integers(0, 0x1FFFFFFF),
    st.binary(min_size=0, max_size=8) | st.sampled_from([b"\x00" * 8, b"\xff" * 8, b"\x0f" * 8]),
)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(frames)
def test_stuff_count_matches_constructive_stuffing(msg: can.Message) -> None:
    bits = stuffed_region_bits(msg)
    stuffed = _stuff(bits)
    assert len(stuffed) - len(bits) == count_stuff_bits(bits)
    assert _destuff(stuffed) == bits
    assert "000000" not in "".join(map(str, stuffed))
    assert "111111" not in "".join(map(str, stuffed))
    tail = 13
    assert frame_bits(msg) == len(stuffed) + tail
    assert (
        len(bits) + tail
        <= frame_bits(msg)
        <= worst_case_frame_bits(len(msg.data), msg.is_extended_id)
    )


def test_unstuffed_lengths_per_frame_format() -> None:
    std = can.Message(arbitration_id=0x300, is_extended_id=False, data=bytes(8))
    ext = can.Message(arbitration_id=0x18FF0000, is_extended_id=True, data=bytes(4))
    assert len(stuffed_region_bits(std)) == 34 + 64
    assert len(stuffed_region_bits(ext)) == 54 + 32
    assert frame_bits(can.Message(is_error_frame=True)) == 0
