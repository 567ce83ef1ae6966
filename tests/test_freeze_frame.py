"""Freeze frames (DTC snapshot records) through the real EcuCore: captured on the rising edge
of testFailed with what the core's own output and inputs held on that tick, kept across a
restart, cleared with their DTC; and the UDS bytes they become (ISO 14229-1 0x19 0x03 / 0x04)."""

from __future__ import annotations

import random

import pytest

from ecu.calibration_io import load_calibration
from ecu.core.debug import DebugCore
from ecu.core.dtc import DTC_CODES, TF, DtcKind, dtc_code, dtc_index
from ecu.core.freeze_frame import FIRST, LATEST, FreezeFrames
from ecu.core.pipeline import DTC_SNAPSHOT_WORDS, CoreInput, EcuCore
from ecu.diagnostics import NodeDiagnostics
from ecu.node import EcuNode
from ecu.uds_server import UdsServer
from tests.c_build import needs_cc

CAL = load_calibration()
STUCK_FL_BODY = dtc_index(DtcKind.BODY_STUCK, 0)
SPEED_50_KPH_Q9_7 = 50 * 128
STUCK_COUNTS = 2100


class Drive:
    """Noisy +1 g inputs on every corner (no sensor is stuck), FL body optionally frozen."""

    def __init__(self, core: EcuCore | DebugCore) -> None:
        self.core = core
        self.rng = random.Random(8608)
        self.tick = 0
        self.history: list[tuple[CoreInput, object]] = []

    def run(self, n: int, fl_body_stuck: bool, speed_q9_7: int = SPEED_50_KPH_Q9_7) -> None:
        for _ in range(n):
            body = [2048 + self.rng.randint(-20, 20) for _ in range(4)]
            wheel = tuple(2048 + self.rng.randint(-60, 60) for _ in range(4))
            if fl_body_stuck:
                body[0] = STUCK_COUNTS
            ride = tuple(self.rng.randint(-40, 40) for _ in range(4))
            inp = CoreInput(self.tick, tuple(body), wheel, (True,) * 4,  # type: ignore[arg-type]
                            speed_q9_7, ride, (self.tick % 4 == 0,) * 4)  # type: ignore[arg-type]
            self.history.append((inp, self.core.step(inp)))
            self.tick += 1

    def rising_edges(self, index: int) -> list[int]:
        """Steps (0-based, this drive) whose output first shows testFailed of ``index``."""
        out, before = [], 0
        for k, (_, o) in enumerate(self.history):
            st = o.dtc_status[index]  # type: ignore[attr-defined]
            if st & TF and not before & TF:
                out.append(k)
            before = st
        return out


def _expected_record(drive: Drive, step: int, cycle: int, cycle_start_step: int) -> tuple:
    inp, out = drive.history[step]
    c = out.corners[0]  # type: ignore[attr-defined]
    return (cycle, step - cycle_start_step, inp.speed_q9_7, c.state, c.health_q15,
            c.confidence_halfpct, c.vrel_rms_q6_mmps)


def test_a_stuck_sensor_freezes_its_tick_and_a_second_occurrence_only_the_latest() -> None:
    core = EcuCore(CAL)
    drive = Drive(core)
    drive.run(300, fl_body_stuck=True)
    edges = drive.rising_edges(STUCK_FL_BODY)
    assert len(edges) == 1 and 150 < edges[0] < 300  # 100 repeats, then +100 to qualify
    first = core.freeze.record(STUCK_FL_BODY, FIRST)
    assert first is not None and core.freeze.record(STUCK_FL_BODY, LATEST) is first
    assert first.words()[:7] == _expected_record(drive, edges[0], 0, 0)
    assert (first.body_q4_11, first.wheel_q4_11, first.ride_s12) == (
        STUCK_COUNTS, drive.history[edges[0]][0].wheel_q4_11[0],
        drive.history[edges[0]][0].ride_height_s12[0])
    assert core.freeze.occurrences_u8[STUCK_FL_BODY] == 1
    assert sum(core.freeze.occurrences_u8) == 1  # nothing else failed
    # unstuck until testFailed falls, then stuck again in a new operation cycle, speed unknown
    drive.run(400, fl_body_stuck=False)
    assert not core.dtc.status_u8[STUCK_FL_BODY] & TF
    core.start_operation_cycle()
    start = len(drive.history)
    drive.run(300, fl_body_stuck=True, speed_q9_7=-1)
    edges = drive.rising_edges(STUCK_FL_BODY)
    assert len(edges) == 2
    latest = core.freeze.record(STUCK_FL_BODY, LATEST)
    assert latest is not None and core.freeze.record(STUCK_FL_BODY, FIRST) is first
    assert latest.words()[:7] == _expected_record(drive, edges[1], 1, start)
    assert latest.speed_q9_7 == -1
    assert core.freeze.occurrences_u8[STUCK_FL_BODY] == 2


def test_freeze_frames_survive_a_restart_and_go_with_their_dtc() -> None:
    core = EcuCore(CAL)
    Drive(core).run(300, fl_body_stuck=True)
    snap = core.dtc_snapshot()
    assert len(snap) == DTC_SNAPSHOT_WORDS + FreezeFrames.snapshot_words(44)
    restarted = EcuCore(CAL, snap)
    for number in (FIRST, LATEST):
        a = core.freeze.record(STUCK_FL_BODY, number)
        b = restarted.freeze.record(STUCK_FL_BODY, number)
        assert a is not None and b is not None and a.words() == b.words()
    assert restarted.freeze.cycle_u16 == 1  # the restart began the next operation cycle
    other = dtc_index(DtcKind.DAMPER, 1)
    restarted.freeze.capture(other, (0,) * 12)  # a second DTC with a record
    restarted.clear_dtcs(STUCK_FL_BODY)
    assert restarted.freeze.record(STUCK_FL_BODY, FIRST) is None
    assert restarted.freeze.occurrences_u8[STUCK_FL_BODY] == 0
    assert restarted.dtc.status_u8[STUCK_FL_BODY] == 0x50
    assert restarted.freeze.record(other, FIRST) is not None  # untouched
    restarted.clear_dtcs()
    assert restarted.freeze.record(other, FIRST) is None and restarted.freeze.cycle_u16 == 0
    with pytest.raises(ValueError, match="DTC index"):
        restarted.clear_dtcs(44)


@pytest.mark.parametrize("word, value, message", [
    (DTC_SNAPSHOT_WORDS + 0, 2, "version"),
    (DTC_SNAPSHOT_WORDS + 2, -1, "cycle count"),
    (DTC_SNAPSHOT_WORDS + 3 + 31 * STUCK_FL_BODY, 0, "disagree"),  # occurrences 0, records
    (DTC_SNAPSHOT_WORDS + 3 + 31 * STUCK_FL_BODY + 1, 2, "present flag"),
    (DTC_SNAPSHOT_WORDS + 3 + 31 * STUCK_FL_BODY + 1 + 12, 40000, "body_q4_11"),
])
def test_a_damaged_freeze_frame_memory_is_refused_by_name(word: int, value: int,
                                                          message: str) -> None:
    core = EcuCore(CAL)
    Drive(core).run(300, fl_body_stuck=True)
    snap = list(core.dtc_snapshot())
    snap[word] = value
    with pytest.raises(ValueError, match=message):
        EcuCore(CAL, tuple(snap))
    with pytest.raises(ValueError, match="words"):
        EcuCore(CAL, tuple(snap[:-1]))


def test_debug_mode_checks_the_freeze_frame_words() -> None:
    core = EcuCore(CAL)
    debug = DebugCore(core)
    Drive(debug).run(300, fl_body_stuck=True)
    assert core.freeze.record(STUCK_FL_BODY, FIRST) is not None
    before = debug.checked
    core.freeze.first[STUCK_FL_BODY].body_q4_11 = 1 << 15  # type: ignore[union-attr]
    with pytest.raises(OverflowError, match="body_q4_11"):
        debug.step(CoreInput(10**6, (2048,) * 4, (2048,) * 4, (True,) * 4, -1))
    assert before > 0


def test_the_uds_records_carry_the_captured_values() -> None:
    """0x19 0x03 lists the stored records; 0x19 0x04 returns the four DIDs in the layouts of
    docs/dtc.md, decoded here by hand from the captured record."""
    core = EcuCore(CAL)
    drive = Drive(core)
    drive.run(300, fl_body_stuck=True)
    node = EcuNode(core, lambda msg: None)
    node.last_output = drive.history[-1][1]
    server = UdsServer(NodeDiagnostics(node, core), lambda: 0.0)
    code = dtc_code(DtcKind.BODY_STUCK, 0)
    ident = server.handle(bytes((0x19, 0x03)))
    assert ident == bytes((0x59, 0x03)) + code.to_bytes(3, "big") + b"\x01" + \
        code.to_bytes(3, "big") + b"\x02"
    response = server.handle(bytes((0x19, 0x04)) + code.to_bytes(3, "big") + b"\x01")
    assert response is not None
    rec = core.freeze.record(STUCK_FL_BODY, FIRST)
    assert rec is not None
    assert response[:6] == bytes((0x59, 0x04)) + code.to_bytes(3, "big") + \
        bytes((core.dtc.status_u8[STUCK_FL_BODY],))
    assert response[6:8] == b"\x01\x04"  # record 1, four identifiers
    body = response[8:]
    assert body[0:2] == b"\xfd\x20"
    assert int.from_bytes(body[2:4], "big") == rec.cycle_u16 == 0
    assert int.from_bytes(body[4:8], "big") == rec.tick_u32
    assert int.from_bytes(body[8:10], "big") == SPEED_50_KPH_Q9_7
    assert body[10:12] == b"\xfd\x00" and body[12] == rec.state_u8
    assert int.from_bytes(body[13:15], "big") == rec.health_u16
    assert body[18:20] == b"\xfd\x10"
    assert int.from_bytes(body[20:22], "big") == rec.load_kg_u16
    assert body[27:29] == b"\xfd\x30"
    assert int.from_bytes(body[29:31], "big", signed=True) == STUCK_COUNTS
    assert len(body) == 2 + 8 + 2 + 6 + 2 + 7 + 2 + 6


def test_the_ecu_moves_a_stored_memory_that_does_not_fit_aside(tmp_path, capsys) -> None:
    """An intact file (CRC good) whose snapshot this ECU refuses is kept, not overwritten."""
    import argparse

    from ecu.dtc_store import load_snapshot, save_snapshot
    from tools.cmd_ecu import SnapshotStore, core_from_store

    store = SnapshotStore(tmp_path / "dtc.json")
    short = EcuCore(CAL).dtc_snapshot()[:-1]
    save_snapshot(store.path, short)
    core = core_from_store(argparse.Namespace(calibration=None, corners=None), store,
                           store.load())
    assert core.dtc.status_bytes() == (0x50,) * 44  # a cleared memory
    assert not store.path.exists()
    assert load_snapshot(tmp_path / "dtc.json.rejected").snapshot == short
    err = capsys.readouterr().err
    assert "does not fit this ECU" in err and "dtc.json.rejected" in err


@needs_cc
def test_the_c_firmware_moves_a_memory_it_refuses_aside(tmp_path, capsys) -> None:
    """`shockbench ecu --firmware c`: the same for words the C refuses (here one word
    short), and a memory it accepts restores the Python's status bytes."""
    import argparse

    from ecu.dtc_store import load_snapshot, save_snapshot
    from tools.cmd_ecu import SnapshotStore, c_node_from_store

    args = argparse.Namespace(calibration=None, corners=None)
    store = SnapshotStore(tmp_path / "dtc.json")
    core = EcuCore(CAL)
    Drive(core).run(300, fl_body_stuck=True)  # a failed sensor DTC with its freeze frame
    assert core.freeze.record(STUCK_FL_BODY, FIRST) is not None
    save_snapshot(store.path, core.dtc_snapshot()[:-1])
    node = c_node_from_store(args, store, store.load())
    assert node.refused_words == -1  # the length
    assert not store.path.exists()
    assert load_snapshot(tmp_path / "dtc.json.rejected").snapshot == core.dtc_snapshot()[:-1]
    assert "does not fit this ECU" in capsys.readouterr().err
    save_snapshot(store.path, core.dtc_snapshot())
    node = c_node_from_store(args, store, store.load())
    assert node.refused_words is None and store.path.exists()
    restored = EcuCore(CAL, core.dtc_snapshot())  # the Python on the same words
    want = bytes.fromhex("5902FF") + b"".join(
        code.to_bytes(3, "big") + bytes((st,))
        for code, st in zip(DTC_CODES, restored.dtc.status_bytes(), strict=True) if st)
    assert node.uds(bytes.fromhex("1902FF"), False, 0) == want
    code = dtc_code(DtcKind.BODY_STUCK, 0).to_bytes(3, "big")
    record = node.uds(bytes.fromhex("1904") + code + b"\x01", False, 0)
    assert record is not None and record[:5] == bytes.fromhex("5904") + code  # first record
    assert record[6:8] == b"\x01\x04"  # stored: record 1, four DIDs


def test_with_dtc_setting_off_a_stuck_sensor_stores_nothing_until_it_is_on_again() -> None:
    """ControlDTCSetting off freezes the memory: no status change, no freeze frame; on again,
    the still stuck sensor fails after its debounce, and only then is a frame captured."""
    core = EcuCore(CAL)
    drive = Drive(core)
    core.dtc.dtc_setting_on = False
    drive.run(400, fl_body_stuck=True)
    assert core.dtc.status_u8 == [0x50] * 44  # as cleared: nothing was even tested
    assert core.freeze.record(STUCK_FL_BODY, FIRST) is None
    core.dtc.dtc_setting_on = True
    start = len(drive.history)
    drive.run(300, fl_body_stuck=True)
    edges = drive.rising_edges(STUCK_FL_BODY)
    assert len(edges) == 1 and edges[0] >= start + 99  # the debounce counted from zero
    record = core.freeze.record(STUCK_FL_BODY, FIRST)
    assert record is not None and record.tick_u32 == edges[0]
