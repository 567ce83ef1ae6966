"""ECU frame boundary and node: decode errors, tick alignment, output schedule."""

from __future__ import annotations

from typing import NamedTuple

import can
import pytest

from dbc import codec
from ecu import io
from ecu.node import EcuNode, TickAligner
from plant.frames import ignition_off_frame, iter_frames
from tests.test_bus import synthetic_result

# ---- ecu.io --------------------------------------------------------------------------------

def test_decode_accel_raw_counts_and_named_errors() -> None:
    frame = codec.encode("ACCEL_RR", {"BODY_ACCEL": -32768, "WHEEL_ACCEL": 32767,
                                      "SAMPLE_TICK": 65535, "SENSOR_STATUS": 2}, 9)
    s = io.decode_accel(frame)
    assert s == io.AccelSample(3, 65535, -32768, 32767, 2)
    assert all(isinstance(v, int) for v in s)
    with pytest.raises(io.UnknownFrameError, match="0x110 is not an ACCEL"):
        io.decode_accel(codec.encode("VEHICLE_SPEED", {"SPEED": 1}, 0))
    short = can.Message(arbitration_id=0x103, data=bytes(frame.data[:6]), is_extended_id=False)
    with pytest.raises(io.FrameLengthError, match="ACCEL_RR"):
        io.decode_accel(short)
    bad = can.Message(arbitration_id=0x103, data=bytes(frame.data), is_extended_id=False)
    bad.data[4] ^= 0x01
    with pytest.raises(io.E2ECrcError, match="ACCEL_RR"):
        io.decode_accel(bad)
    rx = io.Receivers()
    io.decode_accel(frame, rx)
    with pytest.raises(io.E2ECounterError, match="repeated"):
        io.decode_accel(frame, rx)
    jumped = codec.encode("ACCEL_RR", {"SAMPLE_TICK": 3, "SENSOR_STATUS": 0, "BODY_ACCEL": 0,
                                       "WHEEL_ACCEL": 0}, (9 + 5) % 16)
    with pytest.raises(io.E2ECounterError, match="jumped"):
        io.decode_accel(jumped, rx)


def test_decode_ride_height_raw_values_and_named_errors() -> None:
    values = {"RIDE_HEIGHT_FL": -2048, "RIDE_HEIGHT_FR": 2047, "RIDE_HEIGHT_RL": -7,
              "RIDE_HEIGHT_RR": 420}
    frame = codec.encode("RIDE_HEIGHT", {"SENSOR_STATUS": 1, **values}, 3)
    assert io.decode_ride_height(frame) == (-2048, 2047, -7, 420)
    assert io.decode_ride_height_frame(frame) == io.RideHeightFrame((-2048, 2047, -7, 420), 1)
    assert all(isinstance(v, int) for v in io.decode_ride_height(frame))
    assert io.RIDE_ID == 0x104 and io.RIDE_ID in io.RX_IDS
    with pytest.raises(io.UnknownFrameError, match="is not RIDE_HEIGHT"):
        io.decode_ride_height(codec.encode("VEHICLE_SPEED", {"SPEED": 1}, 0))
    bad = can.Message(arbitration_id=0x104, data=bytes(frame.data), is_extended_id=False)
    bad.data[6] ^= 0x10
    with pytest.raises(io.E2ECrcError, match="RIDE_HEIGHT"):
        io.decode_ride_height(bad)
    rx = io.Receivers()
    with pytest.raises(io.E2ECrcError, match="RIDE_HEIGHT"):
        io.decode_ride_height(bad, rx)
    assert io.decode_ride_height(frame, rx) == (-2048, 2047, -7, 420)
    with pytest.raises(io.E2ECounterError, match="repeated"):
        io.decode_ride_height(frame, rx)


def test_encode_outputs_round_trip() -> None:
    senders = io.Senders()
    status = Status(3, 22938, 180, 2, 4321)
    frames = [io.encode_damper_status(1, status, senders) for _ in range(17)]
    assert [codec.decode(f).signals["COUNTER"] for f in frames] == [*range(16), 0]
    s = codec.decode(frames[0]).signals
    assert (s["STATE"], s["HEALTH"], s["CONFIDENCE"], s["SATURATION_COUNT"], s["VREL_RMS"]) == \
        tuple(status)
    dtc = codec.decode(io.encode_dtc_report(5, 0x5A0111, 0xAF, 40, True, senders)).signals
    assert (dtc["DTC_INDEX"], dtc["DTC_CODE"], dtc["DTC_STATUS"], dtc["DTC_TOTAL"],
            dtc["AMBER_LAMP"]) == (5, 0x5A0111, 0xAF, 40, 1)


# ---- TickAligner ---------------------------------------------------------------------------

def feed(aligner: TickAligner, samples: list[tuple[int, int]]) -> list:
    out = []
    for corner, tick in samples:
        out += aligner.add(corner, tick % 65536, 100 * corner + tick, -tick)
    return out


def test_aligner_releases_complete_ticks_in_order_across_wrap() -> None:
    a = TickAligner()
    ticks = [65534 + k for k in range(5)]  # wraps 65535 -> 0
    out = feed(a, [(c, t) for t in ticks for c in range(4)])
    assert [t.tick for t in out] == ticks  # complete ticks go out at once, unwrapped
    assert all(all(t.sample_ok) for t in out)
    assert out[2].body_q4_11 == (65536, 65636, 65736, 65836)


def test_aligner_missing_corner_and_gap() -> None:
    a = TickAligner(window_ticks=2)
    samples = [(c, t) for t in range(20) for c in range(4)
               if not (t == 5 and c == 2) and not 10 <= t <= 12]
    out = feed(a, samples) + a.flush()
    assert [t.tick for t in out] == list(range(20))
    assert out[5].sample_ok == (True, True, False, True)
    for t in (10, 11, 12):
        assert out[t].sample_ok == (False,) * 4
    assert sum(not all(t.sample_ok) for t in out) == 4


def test_aligner_late_duplicate_and_resync() -> None:
    a = TickAligner(window_ticks=2, max_gap_ticks=50)
    feed(a, [(c, t) for t in range(10) for c in range(4)])
    assert feed(a, [(0, 3)]) == []  # late
    feed(a, [(0, 10)])
    feed(a, [(0, 10)])  # duplicate
    assert (a.late_frames, a.duplicate_frames) == (1, 1)
    out = feed(a, [(c, 5000) for c in range(4)])  # plant restarted far ahead
    assert a.resyncs == 1
    assert [t.tick for t in out] == [10, 5000]


# ---- EcuNode with a recording core --------------------------------------------------------

class Status(NamedTuple):
    state: int
    health_q15: int
    confidence_halfpct: int
    saturation_count: int
    vrel_rms_q6_mmps: int


class Output(NamedTuple):
    corners: tuple
    dtc_codes: tuple
    dtc_status: tuple
    amber_lamp: bool


class Inp(NamedTuple):  # the fields of ecu.core.pipeline.CoreInput
    tick: int
    body_q4_11: tuple
    wheel_q4_11: tuple
    sample_ok: tuple
    speed_q9_7: int
    ride_height_s12: tuple = (0, 0, 0, 0)
    ride_fresh: tuple = (False, False, False, False)


class RecordingCore:
    """Stands in for EcuCore: records inputs; DTC 2 fails from tick 300 on."""

    N_DTC = 8

    def __init__(self) -> None:
        self.inputs: list[Inp] = []
        self.cycles = 0

    def step(self, inp: Inp) -> Output:
        self.inputs.append(inp)
        status = tuple(0x50 | (0x89 if i == 2 and inp.tick >= 300 else 0)
                       for i in range(self.N_DTC))
        corner = Status(2, 32768, 200, 0, inp.tick % 65536)
        return Output((corner,) * 4, tuple(0x5A0000 + i for i in range(self.N_DTC)), status,
                      inp.tick >= 300)

    def start_operation_cycle(self) -> None:
        self.cycles += 1

    def dtc_snapshot(self) -> tuple[int, ...]:
        return (len(self.inputs) >= 301,)


def run_node(frames: list[can.Message]) -> tuple[RecordingCore, EcuNode, list, list]:
    core = RecordingCore()
    sent: list[can.Message] = []
    saved: list[tuple[int, ...]] = []
    node = EcuNode(core, sent.append, save_snapshot=saved.append, core_input=Inp,
                   warn=lambda text: None)
    for f in frames:
        node.on_frame(f)
    return core, node, sent, saved


def test_node_steps_every_tick_and_schedules_outputs() -> None:
    frames = list(iter_frames(synthetic_result(400)))
    frames.append(ignition_off_frame(400))
    core, node, sent, saved = run_node(frames)
    assert [i.tick for i in core.inputs] == list(range(400))
    assert all(all(i.sample_ok) for i in core.inputs)
    # tick 0 completes before its VEHICLE_SPEED frame (sent after the ACCEL frames) arrives
    assert core.inputs[0].speed_q9_7 == -1
    assert all(i.speed_q9_7 == 80 * 128 for i in core.inputs[1:])
    assert core.cycles == 1  # ignition on seen once
    decoded = [codec.decode(m) for m in sent]
    status = [d for d in decoded if d.name.startswith("DAMPER_STATUS")]
    dtc = [d for d in decoded if d.name == "DTC_REPORT"]
    # ticks 0, 20, ..., 380 plus the ignition-off report
    assert len(status) == 4 * (20 + 1)
    assert [d.signals["VREL_RMS"] for d in status if d.name == "DAMPER_STATUS_FL"][:3] == \
        [0, 20, 40]
    # all DTCs at tick 0 and 200, DTC 2 on change at tick 300, all at ignition off
    assert len(dtc) == 8 + 8 + 1 + 8
    change = dtc[16].signals
    assert (change["DTC_INDEX"], change["DTC_STATUS"], change["AMBER_LAMP"]) == (2, 0xD9, 1)
    assert saved == [(False,), (True,)]
    assert node.summary()["errors"] == {}


def test_node_flags_e2e_bad_and_missing_corners() -> None:
    frames = list(iter_frames(synthetic_result(120)))
    by_key = {(codec.decode(f).name, codec.decode(f).signals.get("SAMPLE_TICK")): i
              for i, f in enumerate(frames)}
    bad = frames[by_key[("ACCEL_RL", 50)]]
    bad.data[3] ^= 0x40  # bit flip: CRC error
    del frames[by_key[("ACCEL_FR", 100)]]  # lost frame
    core, node, sent, _ = run_node(frames)
    node.finish()
    ok = {i.tick: i.sample_ok for i in core.inputs}
    assert sorted(ok) == list(range(120))
    assert ok[50] == (True, True, False, True)
    assert ok[100] == (True, False, True, True)
    assert sum(not all(v) for v in ok.values()) == 2
    assert node.summary()["errors"] == {"E2ECrcError": 1}


def test_node_with_the_real_core_and_dtc_store(tmp_path) -> None:
    import ecu.core.pipeline as core_mod
    from ecu.calibration_io import load_calibration
    from ecu.dtc_store import load_snapshot, save_snapshot
    from plant import sim
    from plant.scenario import Scenario

    result = sim.run(Scenario(road_class="C", speed_kph=80.0, duration_s=3.0, seed=2))
    frames = [*iter_frames(result), ignition_off_frame(len(result.time_s))]
    core = core_mod.EcuCore(load_calibration())
    sent: list[can.Message] = []
    store = tmp_path / "dtc.json"
    node = EcuNode(core, sent.append, save_snapshot=lambda snap: save_snapshot(store, snap))
    for f in frames:
        node.on_frame(f)
    assert node.ticks == 600 and node.summary()["errors"] == {}
    decoded = [codec.decode(m) for m in sent]  # every output E2E-valid
    for c in ("FL", "FR", "RL", "RR"):
        n = sum(d.name == f"DAMPER_STATUS_{c}" for d in decoded)
        assert n == 600 // 20 + 1  # every 100 ms of sample time + ignition-off report
    totals = {d.signals["DTC_TOTAL"] for d in decoded if d.name == "DTC_REPORT"}
    assert totals == {len(node.last_output.dtc_codes)}
    assert load_snapshot(store).snapshot == tuple(core.dtc_snapshot())


# ---- RIDE_HEIGHT through the node ----------------------------------------------------------

def ride_result(n: int, ride: dict) -> object:
    """synthetic_result with ride-height counts (one per tick) for the corners in `ride`."""
    result = synthetic_result(n)
    result.ride_raw = ride
    return result


def test_ride_height_frames_reach_the_core_fresh_once() -> None:
    import numpy as np

    n = 40
    ride = {c: (np.arange(n) * 3 + k * 100 - 150).astype(np.int16)
            for k, c in enumerate(("fl", "fr", "rl", "rr"))}
    frames = list(iter_frames(ride_result(n, ride)))
    ride_frames = [f for f in frames if f.arbitration_id == io.RIDE_ID]
    assert len(ride_frames) == n // 4  # ticks 0, 4, ..., 36
    core, node, _, _ = run_node(frames)
    node.finish()
    assert node.summary()["errors"] == {}
    inputs = {i.tick: i for i in core.inputs}
    assert sorted(inputs) == list(range(n))
    # tick k's RIDE_HEIGHT follows tick k's ACCEL frames, so tick k + 1 is the first step
    # after it: fresh there only, with tick k's values, which stay until the next frame
    for tick, inp in inputs.items():
        sent = (tick - 1) // 4 * 4  # tick of the latest frame before this step
        if tick == 0:
            assert inp.ride_height_s12 == (0, 0, 0, 0) and inp.ride_fresh == (False,) * 4
            continue
        want = tuple(int(ride[c][sent]) for c in ("fl", "fr", "rl", "rr"))
        assert inp.ride_height_s12 == want, tick
        assert inp.ride_fresh == ((True,) * 4 if tick % 4 == 1 else (False,) * 4), tick
    assert sum(any(i.ride_fresh) for i in core.inputs) == n // 4


def test_ride_height_bad_crc_counted_status_and_limits_not_fresh() -> None:
    import numpy as np

    n = 24
    ride = {"fl": np.full(n, 100, dtype=np.int16), "fr": np.full(n, -2048, dtype=np.int16),
            "rl": np.full(n, 2047, dtype=np.int16), "rr": np.full(n, -5, dtype=np.int16)}
    frames = list(iter_frames(ride_result(n, ride)))
    index = [k for k, f in enumerate(frames) if f.arbitration_id == io.RIDE_ID]
    frames[index[2]].data[3] ^= 0x01  # tick 8's frame: CRC error
    status = codec.decode(frames[index[4]]).signals  # tick 16's frame: SENSOR_STATUS fault
    status["SENSOR_STATUS"] = 2
    del status["CRC"], status["COUNTER"]
    frames[index[4]] = codec.encode("RIDE_HEIGHT", status, 4, timestamp=frames[index[4]].timestamp)
    core, node, _, _ = run_node(frames)
    node.finish()
    assert node.summary()["errors"] == {"E2ECrcError": 1}
    fresh = {i.tick: i.ride_fresh for i in core.inputs}
    # limits (-2048, 2047) never fresh; the corrupt frame is not passed (tick 9 not fresh),
    # the SENSOR_STATUS fault makes every corner not fresh (tick 17)
    assert fresh[1] == fresh[5] == fresh[13] == fresh[21] == (True, False, False, True)
    assert fresh[9] == fresh[17] == (False,) * 4
    assert sum(any(v) for v in fresh.values()) == 4
    values = {i.tick: i.ride_height_s12 for i in core.inputs}
    assert values[9] == values[5] == (100, -2048, 2047, -5)  # still the last valid frame's


def test_quarter_car_ride_height_fills_absent_corners_and_none_without_sensor() -> None:
    import numpy as np

    n = 12
    result = synthetic_result(n)
    result.corners = ("fl", "rr")
    result.ride_raw = {"rr": np.full(n, 77, dtype=np.int16)}
    decoded = [codec.decode(f) for f in iter_frames(result)]
    rides = [d.signals for d in decoded if d.name == "RIDE_HEIGHT"]
    assert len(rides) == 3
    assert all((s["RIDE_HEIGHT_FL"], s["RIDE_HEIGHT_FR"], s["RIDE_HEIGHT_RL"],
                s["RIDE_HEIGHT_RR"]) == (0, 0, 0, 77) for s in rides)
    assert [s["COUNTER"] for s in rides] == [0, 1, 2]
    result.ride_raw = {}
    assert not any(f.arbitration_id == io.RIDE_ID for f in iter_frames(result))
