"""The batch replay (tools.replay.fast) against the streaming engine, the reference: every
output frame (id, bytes, log time) and every counter of the result must be equal, on a plant
log long enough to confirm DTCs and on logs with injected faults, where the batch engine
either handles the fault or `auto` falls back to the streaming engine."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace

import can
import cantools
import numpy as np
import pytest

from dbc import codec, e2e, load_database
from plant.frames import ignition_off_frame, iter_frames, write_log
from plant.scenario import Scenario
from plant.sim import run
from tests.c_build import needs_cc
from tools import cli
from tools.replay import engine as engine_module
from tools.replay import fast, replay_file
from tools.replay.fast import Irregular
from tools.replay.table import e2e_crc_ok, signal_values, words

FIXTURES = Path(__file__).resolve().parent / "fixtures"
WORN = Scenario(road_class="C", speed_profile="ramp:30:90:20", duration_s=90.0, sensor="mems",
                health=(0.6, 1.0, 1.0, 0.7), seed=3)
ACCEL_FL = codec.message("ACCEL_FL").frame_id
SPEED = codec.message("VEHICLE_SPEED").frame_id
CYCLE = codec.message("OPERATION_CYCLE").frame_id


def signature(path: Path, engine: str) -> tuple[str, dict, list, list, dict]:
    r = replay_file(path, keep_outputs=True, keep_recorded=True, engine=engine)
    doc = r.as_json()
    used = doc.pop("engine")
    doc.pop("engine_reason")
    outputs = [(m.arbitration_id, bytes(m.data), m.timestamp) for m in r.outputs]
    recorded = [(m.arbitration_id, bytes(m.data), m.timestamp) for m in r.recorded_outputs]
    return used, doc, outputs, recorded, r.timeline


def assert_same(path: Path, engine: str = "batch") -> tuple[str, dict]:
    """`engine` vs streaming, everything equal; returns (engine that ran, the JSON doc)."""
    used, doc, outputs, recorded, timeline = signature(path, engine)
    ref_used, ref_doc, ref_outputs, ref_recorded, ref_timeline = signature(path, "streaming")
    assert ref_used == "streaming"
    assert doc == ref_doc
    assert outputs == ref_outputs
    assert recorded == ref_recorded
    assert timeline == ref_timeline
    return used, doc


@pytest.fixture(scope="module")
def worn_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("fast") / "worn.log"
    write_log(run(WORN), path)
    return path


@pytest.fixture(scope="module")
def short_frames(worn_log: Path) -> list[can.Message]:
    """The first 3 s of the worn drive (600 ticks), as python-can reads them."""
    frames = []
    for m in can.LogReader(worn_log):
        if m.arbitration_id in (0x100, 0x101, 0x102, 0x103) and \
                codec.decode(m).signals["SAMPLE_TICK"] >= 600:
            break
        frames.append(m)
    return frames


def write(frames: list[can.Message], path: Path, extra_lines: tuple[str, ...] = ()) -> Path:
    with can.Logger(path) as log:
        for f in frames:
            log.on_message_received(f)
    if extra_lines:
        with path.open("a") as fh:
            fh.write("\n".join(extra_lines) + "\n")
    return path


def test_plant_log_with_worn_corners_is_identical_and_confirms(
        worn_log: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(fast, "BLOCK_TICKS", 997)  # many BatchEcu.run blocks, odd bounds
    used, doc = assert_same(worn_log, "auto")  # 3 MB: auto picks batch
    assert used == "batch"
    assert doc["ticks"] == 90 * 200 and doc["frames_used"] == doc["frames_read"]
    assert doc["corners"]["FL"]["service_damper"] and doc["corners"]["RR"]["service_damper"]
    assert not doc["corners"]["FR"]["service_damper"]
    assert doc["amber_lamp"] is True


@pytest.mark.parametrize("suffix", [".asc", ".blf"])
def test_other_formats(short_frames: list[can.Message], tmp_path: Path, suffix: str) -> None:
    used, _ = assert_same(write(short_frames, tmp_path / f"run{suffix}"))
    assert used == "batch"


def accel_positions(frames: list[can.Message], tick: int) -> list[int]:
    return [i for i, f in enumerate(frames) if 0x100 <= f.arbitration_id <= 0x103
            and codec.decode(f).signals["SAMPLE_TICK"] == tick]


def corrupt_crc(frames: list[can.Message]) -> None:
    frames[accel_positions(frames, 100)[2]].data[0] ^= 0x5A


def drop(frames: list[can.Message]) -> None:
    del frames[accel_positions(frames, 100)[1]]


def duplicate(frames: list[can.Message]) -> None:
    i = accel_positions(frames, 100)[3]
    frames.insert(i + 1, frames[i])


def swap_across_ticks(frames: list[can.Message]) -> None:
    a, b = accel_positions(frames, 100)[3], accel_positions(frames, 101)[0]
    frames[a], frames[b] = frames[b], frames[a]


def restart_sample_tick(frames: list[can.Message]) -> None:
    # the plant restarted: the first second again (ticks 0.., counters 0..) after tick 599
    t_end = frames[-1].timestamp + 0.005
    for f in list(frames[:200 * 4 + 60]):
        frames.append(can.Message(timestamp=t_end + f.timestamp - frames[0].timestamp,
                                  arbitration_id=f.arbitration_id, data=f.data,
                                  is_extended_id=False, channel=f.channel))


def pause_mid_tick(frames: list[can.Message]) -> None:
    for f in frames[accel_positions(frames, 200)[2]:]:
        f.timestamp += 0.5


def repeated_counter(frames: list[can.Message]) -> None:
    i = accel_positions(frames, 50)[0]
    frames[i] = codec.encode("ACCEL_FL", {"SENSOR_STATUS": 0, "BODY_ACCEL": 5, "WHEEL_ACCEL": 7,
                                          "SAMPLE_TICK": 50}, 49 % 16, frames[i].timestamp)


def missing_last_corner(frames: list[can.Message]) -> None:
    del frames[accel_positions(frames, 599)[3]]


ALIGNED: dict[str, tuple[Callable[[list[can.Message]], None], str]] = {
    "e2e-crc": (corrupt_crc, "CRC"),
    "dropped": (drop, "corners"),
    "duplicated": (duplicate, "counter"),  # the E2E receiver sees it first
    "reordered": (swap_across_ticks, "corners"),
    "restart": (restart_sample_tick, "counter"),
    "pause-mid-tick": (pause_mid_tick, "middle of a tick"),
    "repeated-counter": (repeated_counter, "counter"),
    "incomplete-last-tick": (missing_last_corner, "incomplete"),
}


@pytest.mark.parametrize("name", list(ALIGNED))
def test_faults_that_need_the_node_aligner(short_frames: list[can.Message], tmp_path: Path,
                                           name: str) -> None:
    """Not tick-indexed: the batch engine runs the node's receivers and aligner, the batch
    core gets the missing / E2E-bad samples as sample_ok False; the same result."""
    inject, why = ALIGNED[name]
    frames = [can.Message(timestamp=f.timestamp, arbitration_id=f.arbitration_id,
                          data=bytearray(f.data), is_extended_id=f.is_extended_id,
                          channel=f.channel) for f in short_frames]
    inject(frames)
    path = write(frames, tmp_path / "fault.log")
    used, doc = assert_same(path)
    assert used == "batch"
    r = replay_file(path, engine="batch")
    assert r.engine_reason is not None and why in r.engine_reason
    node = doc["ecu"]
    if name == "e2e-crc":
        assert node["errors"] == {"E2ECrcError": 1}
        assert doc["frames_used"] == node["frames_in"] - 1
    if name == "duplicated":
        assert node["errors"] == {"E2ECounterError": 1}
    if name == "restart":
        assert node["resyncs"] == 1
    if name == "pause-mid-tick":  # RL and RR of tick 200 come after the receive timeout
        assert node["late_frames"] == 2
    if name == "reordered":
        assert node["late_frames"] == 0 and node["ticks"] == 600


def chaos_frames(worn_log: Path) -> list[can.Message]:
    """Seeded random faults all over the 90 s drive: frames dropped, duplicated, swapped
    with their neighbour, CRC-corrupted, error frames and pauses."""
    rng = np.random.default_rng(11)
    frames = []
    for f in can.LogReader(worn_log):
        u = rng.random()
        if u < 0.004:
            continue  # dropped
        frames.append(f)
        if u < 0.006:
            frames.append(f)  # duplicated
        elif u < 0.008:
            frames[-1].data = bytearray(f.data)
            frames[-1].data[3] ^= 0x04  # CRC error
        elif u < 0.0085:
            frames.append(can.Message(timestamp=f.timestamp, is_error_frame=True))
    for k in rng.integers(1, len(frames) - 1, 300):  # neighbours swapped
        frames[k], frames[k + 1] = frames[k + 1], frames[k]
    for k in rng.integers(1, len(frames), 3):  # pauses longer than the receive timeout
        for f in frames[k:]:
            f.timestamp += 0.3
    return frames


def test_many_faults_on_the_worn_drive(worn_log: Path, tmp_path: Path,
                                       monkeypatch: pytest.MonkeyPatch) -> None:
    """`chaos_frames`: the aligned route, the same result as the streaming engine, DTCs
    included."""
    monkeypatch.setattr(fast, "BLOCK_TICKS", 4096)
    frames = chaos_frames(worn_log)
    used, doc = assert_same(write(frames, tmp_path / "chaos.log"))
    assert used == "batch"
    node = doc["ecu"]
    assert node["late_frames"] > 0  # (duplicates fail E2E as repeated counters first)
    assert node["errors"]["E2ECrcError"] > 0 and node["errors"]["E2ECounterError"] > 0
    assert doc["dtcs"] and doc["error_frames"] > 0


def test_what_the_batch_engine_leaves_to_the_streaming_engine(
        short_frames: list[can.Message], tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(engine_module, "AUTO_BATCH_MIN_BYTES", 0)  # auto: batch if it can
    frames = list(short_frames)
    frames[700] = can.Message(timestamp=float("nan"), arbitration_id=frames[700].arbitration_id,
                              data=frames[700].data, is_extended_id=False)
    path = write(frames, tmp_path / "nan.log")
    assert "nan" in path.read_text().splitlines()[700].lower()
    used, _ = assert_same(path, "auto")
    assert used == "streaming"
    r = replay_file(path, engine="auto")
    assert r.engine_reason is not None and "finite" in r.engine_reason
    with pytest.raises(Irregular):
        replay_file(path, engine="batch")
    # the CLI: --engine batch on such a log is a one-line error, exit 2
    assert cli.main(["replay", str(path), "--engine", "batch"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "--engine batch" in err and "finite" in err
    # a core that is not a fresh EcuCore (here: one that has stepped) is streamed
    from ecu.core.pipeline import CoreInput
    from tools.replay import build_core

    core = build_core()
    core.step(CoreInput(0, (2048,) * 4, (2048,) * 4, (True,) * 4, -1))
    r = replay_file(path, core=core, engine="auto")
    assert r.engine == "streaming" and "EcuCore" in (r.engine_reason or "")


def swap_within_tick(frames: list[can.Message]) -> None:
    a, b = accel_positions(frames, 100)[0], accel_positions(frames, 100)[3]
    frames[a], frames[b] = frames[b], frames[a]


def unknown_and_error_frames(frames: list[can.Message]) -> None:
    t = frames[300].timestamp
    frames[300:300] = [
        can.Message(timestamp=t, arbitration_id=0x7DF, data=b"\x02\x01\x00", is_extended_id=False),
        can.Message(timestamp=t, arbitration_id=0x100, data=bytes(8), is_extended_id=True),
        can.Message(timestamp=t, arbitration_id=0x18FEF100, data=bytes(8), is_extended_id=True),
        can.Message(timestamp=t, is_error_frame=True, arbitration_id=0x80, data=bytes(8)),
    ]
    frames[1000:1000] = [can.Message(timestamp=t + 1.0, is_error_frame=True)]


def bad_speed_and_cycle_frames(frames: list[can.Message]) -> None:
    speeds = [i for i, f in enumerate(frames) if f.arbitration_id == SPEED]
    cycles = [i for i, f in enumerate(frames) if f.arbitration_id == CYCLE]
    frames[speeds[10]].data[0] ^= 0xFF  # CRC
    f = frames[speeds[30]]
    frames[speeds[30]] = can.Message(timestamp=f.timestamp, arbitration_id=SPEED,
                                     data=bytes(f.data) + b"\0", is_extended_id=False)  # length
    frames[cycles[5]].data[0] ^= 0x01  # CRC
    del frames[speeds[40]]  # a lost frame: within the receiver's counter window (last edit)


def ignition_off_on(frames: list[can.Message]) -> None:
    """Ignition off after tick 299 (a report), on again with cycle number 2 (a new cycle);
    the plant's next OPERATION_CYCLE frame is then out of sequence (counted) and the one
    after starts cycle 1 again; ignition off after the last tick (another report)."""
    cut = accel_positions(frames, 300)[0]
    off = ignition_off_frame(300)
    on = codec.encode("OPERATION_CYCLE", {"IGNITION": 1, "CYCLE_NUMBER": 2},
                      ((off.data[1] & 15) + 1) % 16)
    off.timestamp = on.timestamp = frames[cut].timestamp
    frames[cut:cut] = [off, on]
    end = ignition_off_frame(600)
    end.timestamp = frames[-1].timestamp + 0.005
    frames.append(end)


def pauses_between_ticks_and_jitter(frames: list[can.Message]) -> None:
    rng = np.random.default_rng(4)
    for f in frames[accel_positions(frames, 250)[0]:]:
        f.timestamp += 0.7  # a pause: the receive timeout finds nothing half received
    for f in frames:
        f.timestamp += float(rng.uniform(-0.004, 0.004))  # timestamps go backwards


def recorded_ecu_frames(frames: list[can.Message]) -> None:
    status = codec.encode("DAMPER_STATUS_FL", {"STATE": 2, "HEALTH": 30000, "CONFIDENCE": 0,
                                               "SATURATION_COUNT": 0, "VREL_RMS": 0}, 3,
                          frames[500].timestamp)
    dtc = codec.encode("DTC_REPORT", {"AMBER_LAMP": 0, "DTC_INDEX": 1, "DTC_CODE": 0x5A0192,
                                      "DTC_STATUS": 0x50, "DTC_TOTAL": 40}, 0,
                       frames[900].timestamp)
    frames.insert(900, dtc)
    frames.insert(500, status)


HANDLED: dict[str, Callable[[list[can.Message]], None]] = {
    "reordered-within-tick": swap_within_tick,
    "unknown-ids-and-error-frames": unknown_and_error_frames,
    "bad-speed-and-cycle-frames": bad_speed_and_cycle_frames,
    "ignition-off-and-new-cycle": ignition_off_on,
    "pauses-and-jitter": pauses_between_ticks_and_jitter,
    "recorded-ecu-frames": recorded_ecu_frames,
}


@pytest.mark.parametrize("name", list(HANDLED))
def test_faults_the_batch_engine_handles(short_frames: list[can.Message], tmp_path: Path,
                                         name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(fast, "BLOCK_TICKS", 97)
    frames = [can.Message(timestamp=f.timestamp, arbitration_id=f.arbitration_id,
                          data=bytearray(f.data), is_extended_id=f.is_extended_id,
                          is_error_frame=f.is_error_frame, channel=f.channel)
              for f in short_frames]
    HANDLED[name](frames)
    used, doc = assert_same(write(frames, tmp_path / "fault.log"))
    assert used == "batch"
    if name == "bad-speed-and-cycle-frames":
        assert doc["ecu"]["errors"] == {"E2ECrcError": 2, "FrameLengthError": 1}
    if name == "ignition-off-and-new-cycle":
        assert doc["ecu"]["operation_cycles"] == 3
        assert doc["ecu"]["errors"] == {"E2ECounterError": 1}
    if name == "unknown-ids-and-error-frames":
        assert doc["unknown_frames"] == 2 and doc["error_frames"] == 2
        assert doc["diagnostic_frames"] == 1  # 0x7DF: the UDS functional id


def test_malformed_lines_and_a_wrapping_sample_tick(tmp_path: Path) -> None:
    rng = np.random.default_rng(9)
    n = 400
    corners = ("fl", "fr", "rl", "rr")
    result = SimpleNamespace(
        time_s=1.7e9 + np.arange(n) / 200.0, speed_kph=np.linspace(20.0, 60.0, n),
        corners=corners,
        body_raw={c: (2048 + rng.integers(-300, 300, n)).astype(np.int16) for c in corners},
        wheel_raw={c: (2048 + rng.integers(-3000, 3000, n)).astype(np.int16) for c in corners})
    frames = list(iter_frames(result, start_tick=65536 - 150))  # SAMPLE_TICK wraps at 150
    path = write(frames, tmp_path / "wrap.log", ("(1700000009.0) can0 12G#00", "garbage"))
    used, doc = assert_same(path)
    assert used == "batch" and doc["malformed_lines"] == 2 and doc["ticks"] == n


def test_remote_frames_of_received_ids(short_frames: list[can.Message], tmp_path: Path) -> None:
    remote = [can.Message(timestamp=short_frames[50].timestamp, arbitration_id=arb,
                          is_remote_frame=True, dlc=dlc, is_extended_id=False)
              for arb, dlc in ((ACCEL_FL, 8), (SPEED, 4))]
    frames = list(short_frames)
    frames[50:50] = remote
    used, doc = assert_same(write(frames, tmp_path / "remote.log"))
    assert used == "batch" and doc["ecu"]["errors"] == {"UnknownFrameError": 2}
    # no ACCEL frame at all: speed and cycle frames only, and a remote one
    slow = [f for f in frames if f.arbitration_id in (SPEED, CYCLE)]
    used, doc = assert_same(write(slow, tmp_path / "slow.log"))
    assert used == "batch" and doc["ticks"] == 0 and doc["remote_frames"] == 1


def test_the_other_replay_fixtures(tmp_path: Path) -> None:
    for name in ("short.log", "short.trc", "mixed.log", "foreign.log", "foreign.trc"):
        assert_same(FIXTURES / name)
    empty = tmp_path / "empty.log"
    empty.write_text("")
    assert assert_same(empty)[0] == "batch"


def test_cli_json_names_the_engine(short_frames: list[can.Message], tmp_path: Path,
                                   capsys: pytest.CaptureFixture[str],
                                   monkeypatch: pytest.MonkeyPatch) -> None:
    path = write(short_frames, tmp_path / "run.log")
    assert path.stat().st_size < engine_module.AUTO_BATCH_MIN_BYTES

    def run_cli(engine: str) -> dict:
        assert cli.main(["replay", str(path), "--json", "--engine", engine]) == 0
        return json.loads(capsys.readouterr().out)

    small = run_cli("auto")  # a small log: streaming finishes before numba has loaded
    assert small["engine"] == "streaming" and "small log" in small["engine_reason"]
    monkeypatch.setattr(engine_module, "AUTO_BATCH_MIN_BYTES", 0)
    docs = {engine: run_cli(engine) for engine in ("auto", "batch", "streaming")}
    assert docs["auto"]["engine"] == docs["batch"]["engine"] == "batch"
    assert docs["streaming"]["engine"] == "streaming"
    assert docs["auto"]["engine_reason"] is None
    for doc in (small, *docs.values()):
        doc.pop("engine")
        doc.pop("engine_reason")
    assert docs["auto"] == docs["batch"] == docs["streaming"] == small


# ---- the vectorised decoding against cantools and dbc.e2e (independent implementations) ----

BIG_ENDIAN_DBC = """VERSION ""
BO_ 291 TEST: 8 Vector__XXX
 SG_ A : 7|12@0- (1,0) [0|0] "" Vector__XXX
 SG_ B : 19|5@0+ (1,0) [0|0] "" Vector__XXX
 SG_ C : 40|16@1- (1,0) [0|0] "" Vector__XXX
 SG_ D : 63|8@0+ (1,0) [0|0] "" Vector__XXX
"""


def test_signal_extraction_equals_cantools_on_random_payloads() -> None:
    rng = np.random.default_rng(1)
    data = rng.integers(0, 256, (500, 8), dtype=np.uint8)
    le, be = words(data)
    messages = list(load_database().messages)
    big_endian = cantools.database.load_string(BIG_ENDIAN_DBC, "dbc")
    assert isinstance(big_endian, cantools.database.can.Database)
    messages += list(big_endian.messages)
    for msg in messages:
        for sig in msg.signals:
            got = signal_values(msg, sig.name, le, be)
            want = [msg.decode_simple(bytes(row[:msg.length]), scaling=False,
                                      decode_choices=False)[sig.name] for row in data]
            assert got.tolist() == want, (msg.name, sig.name)


def test_vectorised_e2e_crc_equals_dbc_e2e() -> None:
    rng = np.random.default_rng(2)
    data = rng.integers(0, 256, (400, 8), dtype=np.uint8)
    for name in ("ACCEL_FL", "ACCEL_RR", "VEHICLE_SPEED"):
        length = codec.message(name).length
        protected = np.array([list(e2e.protect(name, bytes(row[:length]), k % 16))
                              + [0] * (8 - length) for k, row in enumerate(data)],
                             dtype=np.uint8)
        assert e2e_crc_ok(name, length, protected).all()
        flipped = protected.copy()
        flipped[np.arange(400), 1 + np.arange(400) % (length - 1)] ^= 0x10
        want = [e2e.crc_ok(name, bytes(row[:length])) for row in flipped]
        assert e2e_crc_ok(name, length, flipped).tolist() == want
        assert not any(want)  # CRC-8H2F detects every single-bit error


def bad_ride_heights(frames: list[can.Message]) -> None:
    """RIDE_HEIGHT faults: a CRC error, a SENSOR_STATUS fault, a corner at the 12-bit limit,
    a lost frame (the next one still in sequence) and a repeated counter."""
    rides = [i for i, f in enumerate(frames) if f.arbitration_id == 0x104]
    assert len(rides) == 150  # 600 ticks, every 4th
    frames[rides[10]].data[4] ^= 0x20
    for k, change in ((20, {"SENSOR_STATUS": 2}), (30, {"RIDE_HEIGHT_RL": 2047})):
        s = codec.decode(frames[rides[k]]).signals
        counter = s.pop("COUNTER")
        del s["CRC"]
        frames[rides[k]] = codec.encode("RIDE_HEIGHT", {**s, **change}, counter,
                                        frames[rides[k]].timestamp)
    frames.insert(rides[50] + 1, frames[rides[50]])  # repeated: counted, not passed
    del frames[rides[40]]


@pytest.mark.parametrize("accel_fault", [False, True])
def test_ride_height_faults_same_in_both_engines(short_frames: list[can.Message],
                                                 tmp_path: Path, accel_fault: bool) -> None:
    frames = [can.Message(timestamp=f.timestamp, arbitration_id=f.arbitration_id,
                          data=bytearray(f.data), is_extended_id=f.is_extended_id,
                          channel=f.channel) for f in short_frames]
    bad_ride_heights(frames)
    if accel_fault:  # the aligned route
        corrupt_crc(frames)
    used, doc = assert_same(write(frames, tmp_path / "ride.log"))
    assert used == "batch"
    assert doc["ecu"]["errors"] == {"E2ECrcError": 1 + accel_fault, "E2ECounterError": 1}
    p = fast.plan(read_table_of(tmp_path / "ride.log"))
    assert (p.irregular is not None) == accel_fault
    assert p.ride is not None and p.ride_fresh is not None
    fresh_ticks = np.flatnonzero(p.ride_fresh.any(axis=1))
    # 150 frames - lost - CRC - status fault = 147; their first step is tick 4 m + 1, but
    # tick 100 with a corner missing is released late (the aligner's window), after the
    # RIDE_HEIGHT frame of tick 100 arrived: that one is fresh at tick 100 itself
    late = [100] if accel_fault else []
    assert fresh_ticks.size == 147
    assert [int(t) for t in fresh_ticks if t % 4 != 1] == late
    assert p.ride_fresh[4 * 30 + 1].tolist() == [True, True, False, True]


def read_table_of(path: Path):
    from tools.replay.logread import ReadStats
    from tools.replay.table import read_table

    return read_table(path, ReadStats(str(path)))


@needs_cc
def test_the_c_engine_gives_the_streaming_result(
        worn_log: Path, short_frames: list[can.Message], tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    """`--engine c`: the batch engine's plan with the C core (c/shockbench_core.h, compiled
    here) stepping the ticks: the streaming engine's result, frame for frame, on the worn
    drive in odd blocks and on a short drive with an ignition off and on between blocks."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.setattr(fast, "BLOCK_TICKS", 997)
    used, doc = assert_same(worn_log, "c")
    assert used == "c" and doc["corners"]["FL"]["service_damper"]
    frames = [can.Message(timestamp=f.timestamp, arbitration_id=f.arbitration_id,
                          data=bytes(f.data), is_extended_id=f.is_extended_id)
              for f in short_frames]
    ignition_off_on(frames)
    used, doc = assert_same(write(frames, tmp_path / "ignition.log"), "c")
    assert used == "c"
    assert cli.main(["replay", str(tmp_path / "ignition.log"), "--engine", "c", "--json"]) == 0


@needs_cc
def test_the_c_node_engine_gives_the_streaming_result(
        worn_log: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """`--engine c-node`: every frame through the C node and core (c/shockbench_node.h and
    cantools' generated code, compiled here): the streaming engine's result, frame for
    frame and timestamp for timestamp, on the worn drive and on its faulty copy."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    used, doc = assert_same(worn_log, "c-node")
    assert used == "c-node" and doc["corners"]["FL"]["service_damper"]
    assert doc["corners"]["RR"]["service_damper"] and not doc["corners"]["FR"]["service_damper"]
    used, doc = assert_same(write(chaos_frames(worn_log), tmp_path / "chaos.log"), "c-node")
    node = doc["ecu"]
    assert node["late_frames"] > 0 and node["errors"]["E2ECrcError"] > 0
    assert doc["dtcs"] and doc["error_frames"] > 0
    assert cli.main(["replay", str(worn_log), "--engine", "c-node", "--corners", "FL",
                     "--json"]) == 0
