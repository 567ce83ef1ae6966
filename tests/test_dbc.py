"""The DBC contract: cantools and canmatrix agree, frames round-trip, bus load by hand."""

from __future__ import annotations

import json
from decimal import Decimal

import canmatrix.formats
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dbc import DBC_PATH, busload, codec, e2e, load_database
from tools.cli import main


def _canmatrix_db():
    matrices = canmatrix.formats.loadp(str(DBC_PATH))
    assert len(matrices) == 1
    return next(iter(matrices.values()))


def test_cantools_and_canmatrix_agree() -> None:
    db = load_database()
    cm = _canmatrix_db()
    assert sorted(f.name for f in cm.frames) == sorted(m.name for m in db.messages)
    for msg in db.messages:
        frame = cm.frame_by_name(msg.name)
        assert frame.arbitration_id.id == msg.frame_id
        assert frame.size == msg.length
        assert int(frame.cycle_time) == msg.cycle_time
        assert int(frame.attributes["E2E_DataID"]) == e2e.data_id_base(msg.name)
        cm_signals = {s.name: s for s in frame.signals}
        assert sorted(cm_signals) == sorted(s.name for s in msg.signals)
        for sig in msg.signals:
            other = cm_signals[sig.name]
            assert other.get_startbit(bit_numbering=1, start_little=True) == sig.start
            assert other.size == sig.length
            assert Decimal(str(other.factor)) == Decimal(str(sig.scale))
            assert Decimal(str(other.offset)) == Decimal(str(sig.offset))
            assert other.is_signed == sig.is_signed
            assert other.is_little_endian == (sig.byte_order == "little_endian")


def test_every_message_is_e2e_profile2_with_crc_and_counter_in_place() -> None:
    for msg in load_database().messages:
        by_name = {s.name: s for s in msg.signals}
        assert (by_name["CRC"].start, by_name["CRC"].length) == (0, 8)
        assert (by_name["COUNTER"].start, by_name["COUNTER"].length) == (8, 4)
    ids = [e2e.data_id_base(m.name) for m in load_database().messages]
    # 16 data IDs per message (one per counter value): the lists must not overlap
    assert len({(base + k) % 256 for base in ids for k in range(16)}) == 16 * len(ids)


def _raw_values(msg, draw) -> dict[str, int]:
    values = {}
    for sig in msg.signals:
        if sig.name in ("CRC", "COUNTER"):
            continue
        lo, hi = (-(1 << (sig.length - 1)), (1 << (sig.length - 1)) - 1) if sig.is_signed \
            else (0, (1 << sig.length) - 1)
        values[sig.name] = draw(st.integers(lo, hi))
    return values


@settings(max_examples=200, deadline=None)
@given(data=st.data())
def test_encode_decode_round_trip(data) -> None:
    msg = data.draw(st.sampled_from(load_database().messages))
    values = _raw_values(msg, data.draw)
    counter = data.draw(st.integers(0, 15))
    frame = codec.encode(msg.name, values, counter)
    assert frame.arbitration_id == msg.frame_id and frame.dlc == msg.length
    decoded = codec.decode(frame)
    assert decoded.name == msg.name
    assert decoded.signals["COUNTER"] == counter
    assert {k: decoded.signals[k] for k in values} == values
    # physical decoding (cantools scaling) agrees with raw * factor
    phys = msg.decode(bytes(frame.data), decode_choices=False)
    for sig in msg.signals:
        assert phys[sig.name] == pytest.approx(decoded.signals[sig.name] * sig.scale + sig.offset)


def test_accel_raw_is_sensor_count() -> None:
    # 1 g at rest = 2048 counts: little-endian int16 at byte 2..3
    frame = codec.encode("ACCEL_FL", {"BODY_ACCEL": 2048, "WHEEL_ACCEL": -2, "SAMPLE_TICK": 0x1234,
                                      "SENSOR_STATUS": 0}, 5)
    assert bytes(frame.data[2:]) == bytes([0x00, 0x08, 0xFE, 0xFF, 0x34, 0x12])
    assert frame.data[1] == 5


def test_ride_height_message_layout_and_round_trip() -> None:
    msg = load_database().get_message_by_name("RIDE_HEIGHT")
    assert (msg.frame_id, msg.length, msg.cycle_time) == (0x104, 8, 20)
    assert msg.senders == ["PLANT"]
    assert e2e.data_id_base("RIDE_HEIGHT") == 192
    layout = {s.name: (s.start, s.length, s.is_signed) for s in msg.signals}
    assert layout == {"CRC": (0, 8, False), "COUNTER": (8, 4, False),
                      "SENSOR_STATUS": (12, 4, False),
                      "RIDE_HEIGHT_FL": (16, 12, True), "RIDE_HEIGHT_FR": (28, 12, True),
                      "RIDE_HEIGHT_RL": (40, 12, True), "RIDE_HEIGHT_RR": (52, 12, True)}
    for c in ("FL", "FR", "RL", "RR"):
        sig = msg.get_signal_by_name(f"RIDE_HEIGHT_{c}")
        assert (sig.scale, sig.offset, sig.unit) == (0.05, 0, "mm")
        assert (sig.minimum, sig.maximum) == (-102.4, 102.35)
        assert sig.receivers == ["ECU"]
    values = {"SENSOR_STATUS": 0, "RIDE_HEIGHT_FL": -2048, "RIDE_HEIGHT_FR": 2047,
              "RIDE_HEIGHT_RL": -1, "RIDE_HEIGHT_RR": 350}
    frame = codec.encode("RIDE_HEIGHT", values, 9)
    # 12-bit two's complement fields, little endian from bit 16: packed by hand
    bits = 0
    for k, v in enumerate((-2048, 2047, -1, 350)):
        bits |= (v & 0xFFF) << (12 * k)
    assert bytes(frame.data[2:]) == bits.to_bytes(6, "little")
    assert frame.data[1] == 9  # SENSOR_STATUS 0 in the high nibble, counter in the low
    # E2E profile 2: CRC-8H2F over bytes 1..7 and data ID 192 + counter
    assert frame.data[0] == e2e.profile2_crc(frame.data, (192 + 9) % 256)
    decoded = codec.decode(frame)
    assert decoded.name == "RIDE_HEIGHT"
    assert {k: decoded.signals[k] for k in values} == values
    phys = msg.decode(bytes(frame.data), decode_choices=False)
    assert phys["RIDE_HEIGHT_FL"] == pytest.approx(-102.4)
    assert phys["RIDE_HEIGHT_RR"] == pytest.approx(17.5)
    bad = bytearray(frame.data)
    bad[5] ^= 0x01
    import can

    with pytest.raises(codec.E2ECrcError, match="RIDE_HEIGHT"):
        codec.decode(can.Message(arbitration_id=0x104, data=bytes(bad), is_extended_id=False))


def test_decode_rejects_bad_id_and_length() -> None:
    import can

    with pytest.raises(codec.UnknownFrameError, match="0x7FF"):
        codec.decode(can.Message(arbitration_id=0x7FF, data=bytes(8), is_extended_id=False))
    with pytest.raises(codec.FrameLengthError, match="ACCEL_FL .*7 data bytes, DBC says 8"):
        codec.decode(can.Message(arbitration_id=0x100, data=bytes(7), is_extended_id=False))


# ---- worst-case bus load -------------------------------------------------------------

def test_worst_case_frame_bits_match_literature() -> None:
    # Davis et al. 2007: 8-byte standard frame at most 135 bits (incl. 3-bit IFS),
    # 0-byte 55 bits; extended 8-byte 160 bits.
    assert busload.worst_case_frame_bits(8) == 135
    assert busload.worst_case_frame_bits(0) == 55
    assert busload.worst_case_frame_bits(4) == 95
    assert busload.worst_case_frame_bits(8, extended=True) == 160
    with pytest.raises(ValueError):
        busload.worst_case_frame_bits(9)


def test_bus_load_by_hand() -> None:
    load = busload.bus_load(load_database(), dtc_burst=16)
    # hand calculation: 4 ACCEL x 200/s x 135 bit, RIDE_HEIGHT 50/s x 135, VEHICLE_SPEED
    # 50/s x 95, OPERATION_CYCLE 10/s x 95, 4 DAMPER_STATUS x 10/s x 135, DTC_REPORT 16
    # frames/s x 135
    hand_bits = 4 * 200 * 135 + 50 * 135 + 50 * 95 + 10 * 95 + 4 * 10 * 135 + 16 * 135
    assert hand_bits == 128010
    assert load.bitrate_bps == 500_000
    assert load.bits_per_s == pytest.approx(hand_bits)
    assert load.load_pct == pytest.approx(100 * hand_bits / 500_000)
    assert load.load_pct <= 35.0


def test_cli_dbc_stats(capsys) -> None:
    dtc_total = busload.dtc_total()
    assert main(["dbc", "--stats", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    expected = 4 * 200 * 135 + 50 * 135 + 50 * 95 + 10 * 95 + 4 * 10 * 135 + dtc_total * 135
    assert out["bits_per_s"] == pytest.approx(expected)
    assert out["load_pct"] <= 35.0
    assert main(["dbc", "--stats"]) == 0
    assert "worst-case bus load" in capsys.readouterr().out
    assert main(["dbc", "--stats", "--max-load-pct", "10"]) == 1
    assert main(["dbc", "--stats", "--dtc-total", "300"]) == 2


def test_memo_encoding_gives_the_same_frames_and_still_rejects_bad_values() -> None:
    import random

    from cantools.database.errors import EncodeError

    rng = random.Random(5)
    for _ in range(300):
        signals = {"STATE": rng.randrange(8), "HEALTH": rng.choice([0, 32768, 65535]),
                   "CONFIDENCE": rng.randrange(201), "SATURATION_COUNT": rng.randrange(3),
                   "VREL_RMS": rng.randrange(4)}
        counter = rng.randrange(16)
        plain = codec.encode("DAMPER_STATUS_RL", signals, counter)
        memo = codec.encode("DAMPER_STATUS_RL", signals, counter, memo=True)
        assert bytes(memo.data) == bytes(plain.data)
        assert memo.arbitration_id == plain.arbitration_id
    bad = {"STATE": 0, "HEALTH": 1 << 16, "CONFIDENCE": 0, "SATURATION_COUNT": 0,
           "VREL_RMS": 0}
    for memo_flag in (False, True, True):  # a failed encoding is not remembered
        with pytest.raises(EncodeError):
            codec.encode("DAMPER_STATUS_RL", bad, 0, memo=memo_flag)
