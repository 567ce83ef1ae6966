"""AUTOSAR E2E profile 2: CRC-8H2F against the AUTOSAR check values, receiver statuses."""

from __future__ import annotations

import random

import pytest
from cantools.autosar.end_to_end import compute_profile2_crc

from dbc import codec, e2e
from dbc.e2e import E2EReceiver, E2ESender, E2EStatus


def crc8h2f_bitwise(data: bytes) -> int:
    """Reference CRC-8H2F (poly 0x2F, init 0xFF, xor-out 0xFF), bit by bit."""
    crc = 0xFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x2F) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


# AUTOSAR SWS CRC Library, CRC-8H2F check values
@pytest.mark.parametrize(
    "hex_data, crc",
    [("00000000", 0x12), ("F20183", 0xC2), ("0FAA0055", 0xC6), ("00FF5511", 0x77),
     ("332255AABBCCDDEEFF", 0x11), ("926B55", 0x33), ("FFFFFFFF", 0x6C)],
)
def test_reference_crc_matches_autosar_table(hex_data: str, crc: int) -> None:
    assert crc8h2f_bitwise(bytes.fromhex(hex_data)) == crc
    assert e2e.crc8h2f(bytes.fromhex(hex_data)) == crc  # the table-driven one in use


def test_table_crc_equals_cantools_profile2_crc_on_random_payloads() -> None:
    rng = random.Random(2)
    for _ in range(2000):
        payload = bytes(rng.randrange(256) for _ in range(rng.randrange(2, 9)))
        data_id = rng.randrange(256)
        assert e2e.profile2_crc(payload, data_id) == compute_profile2_crc(payload, data_id)
        assert e2e.profile2_crc(bytearray(payload), data_id) == crc8h2f_bitwise(
            payload[1:] + bytes([data_id]))


def test_protect_matches_profile2_definition() -> None:
    payload = bytes([0, 0xA0, 1, 2, 3, 4, 5, 6])
    for counter in range(16):
        out = e2e.protect("ACCEL_RL", payload, counter)
        assert out[1] == 0xA0 | counter and out[2:] == payload[2:]
        data_id = (48 + counter) % 256  # ACCEL_RL E2E_DataID 48
        assert e2e.data_id("ACCEL_RL", counter) == data_id
        assert out[0] == crc8h2f_bitwise(out[1:] + bytes([data_id]))


def _accel(counter: int, tick: int = 0) -> bytes:
    frame = codec.encode("ACCEL_FL", {"BODY_ACCEL": 2000 + tick, "WHEEL_ACCEL": -7,
                                      "SAMPLE_TICK": tick, "SENSOR_STATUS": 0}, counter)
    return bytes(frame.data)


def test_every_flipped_bit_is_detected() -> None:
    good = _accel(3)
    assert e2e.crc_ok("ACCEL_FL", good)
    for bit in range(64):
        bad = bytearray(good)
        bad[bit // 8] ^= 1 << (bit % 8)
        rx = E2EReceiver("ACCEL_FL")
        assert rx.check(bad) is E2EStatus.ERROR, f"bit {bit}"
        assert rx.last_valid_counter is None


def test_frame_of_another_message_fails_crc() -> None:
    # same bytes, other data ID list (masquerade): rejected
    assert not e2e.crc_ok("ACCEL_FR", _accel(3))


def test_receiver_sequence_statuses() -> None:
    rx = E2EReceiver("ACCEL_FL")
    assert rx.check(None) is E2EStatus.NONEWDATA
    assert rx.check(_accel(14)) is E2EStatus.OK  # first data
    assert rx.check(_accel(15)) is E2EStatus.OK
    assert rx.check(_accel(0)) is E2EStatus.OK  # wraps 15 -> 0
    assert rx.check(_accel(0)) is E2EStatus.REPEATED
    assert rx.check(_accel(2)) is E2EStatus.WRONGSEQUENCE  # counter 1 skipped
    assert rx.check(_accel(3)) is E2EStatus.OK  # resynchronised on 2
    bad = bytearray(_accel(4))
    bad[5] ^= 0x10
    assert rx.check(bad) is E2EStatus.ERROR
    assert rx.check(_accel(4)) is E2EStatus.OK  # the CRC error did not move the state
    assert rx.counts[E2EStatus.OK] == 5 and rx.counts[E2EStatus.ERROR] == 1


def test_receiver_tolerates_configured_loss() -> None:
    rx = E2EReceiver("ACCEL_FL", max_delta_counter=3)
    assert rx.check(_accel(5)) is E2EStatus.OK
    assert rx.check(_accel(7)) is E2EStatus.OK  # one lost
    assert rx.check(_accel(10)) is E2EStatus.OK  # two lost
    assert rx.lost_frames == 3
    assert rx.check(_accel(14)) is E2EStatus.WRONGSEQUENCE  # three lost: too many


def test_sender_counts_and_wraps() -> None:
    tx = E2ESender("VEHICLE_SPEED")
    rx = E2EReceiver("VEHICLE_SPEED")
    payload = codec.encode_payload("VEHICLE_SPEED", {"SPEED": 80 * 128}, 0)
    for k in range(40):
        out = tx.protect(payload)
        assert e2e.counter_of(out) == k % 16
        assert rx.check(out) is E2EStatus.OK


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="out of range"):
        e2e.protect("ACCEL_FL", bytes(8), 16)
    with pytest.raises(ValueError, match="unknown message"):
        e2e.data_id("NOPE", 0)
