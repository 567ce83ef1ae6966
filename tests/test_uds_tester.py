"""UDS over ISO-TP between udsoncan's client (tools/diag_client.py) and the ECU's server on
the real core's event memory: in one process over python-can's virtual bus, and as
`shockbench ecu` / `shockbench diag` processes on the loopback bus."""

from __future__ import annotations

import json
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import can
import pytest
import udsoncan.exceptions

from dbc import codec
from ecu.calibration_io import load_calibration
from ecu.core.dtc import (
    DTC_CODES,
    SENSOR_KINDS,
    DtcKind,
    DtcManager,
    Report,
    dtc_code,
    dtc_index,
)
from ecu.core.pipeline import DTC_SNAPSHOT_WORDS, CoreInput, EcuCore
from ecu.diagnostics import NodeDiagnostics
from ecu.dtc_store import load_snapshot, save_snapshot
from ecu.node import EcuNode
from ecu.uds_server import UdsServer
from ecu.uds_transport import FUNCTIONAL_ID, REQUEST_ID, RESPONSE_ID, UdsEndpoint
from tests.c_build import needs_cc
from tests.test_bus import clean_can_env, use_loopback_bus  # noqa: F401
from tests.test_processes import (
    REPO,
    spawn,
    start_bus,
    stop_and_wait,
    terminate_all,
    wait_for,
)
from tools.cmd_bench import SHOCKBENCH_CMD
from tools.diag_client import connect

FL_DAMPER = 0x5A0092  # C1A00-92 (docs/dtc.md): SAE J2012 C1A00, FTB 0x92
CONFIRMED_WITH_LAMP = 0xAF  # docs/dtc.md timeline: worn window 3 in the first cycle
CLEARED = 0x50  # testNotCompletedSinceLastClear | testNotCompletedThisOperationCycle


def confirm_fl_damper(dtc: DtcManager) -> None:
    """Every sensor test of every corner passes, then three worn windows on FL."""
    passed = tuple(Report.PASSED for _ in SENSOR_KINDS)
    dtc.step([0] * 4, [passed] * 4, [Report.PASSED] * 4)
    for _ in range(3):
        dtc.step([Report.PREFAILED, 0, 0, 0], [passed] * 4, [0] * 4)


class EcuOnBus:
    """The ECU's receive loop in a thread: node and UDS endpoint on a virtual bus."""

    def __init__(self, channel: str) -> None:
        self.channel = channel
        self.core = EcuCore(load_calibration())
        self.bus = can.Bus(interface="virtual", channel=channel)
        self.saved: list[tuple[int, ...]] = []
        self.node = EcuNode(self.core, self.bus.send, save_snapshot=self.saved.append)
        rest = (2048,) * 4  # +1 g, at rest
        self.core.step(CoreInput(0, rest, rest, (True,) * 4, -1))
        confirm_fl_damper(self.core.dtc)
        out = self.core.step(CoreInput(1, rest, rest, (True,) * 4, -1))  # as the node saw it
        self.node.last_output, self.node.last_dtc_status = out, tuple(out.dtc_status)
        server = UdsServer(NodeDiagnostics(self.node, self.core),
                           time.monotonic)
        self.endpoint = UdsEndpoint(server, self.bus.send)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)

    def _loop(self) -> None:
        while not self._stop.is_set():
            self.endpoint.take(self.bus.recv(self.endpoint.wait_s(0.02)))

    def __enter__(self) -> EcuOnBus:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(5)
        self.bus.shutdown()


@pytest.fixture
def ecu_and_tester_bus(request: pytest.FixtureRequest) -> Iterator[tuple[EcuOnBus, can.BusABC]]:
    channel = f"uds-{request.node.name}"
    with EcuOnBus(channel) as ecu:
        bus = can.Bus(interface="virtual", channel=channel)
        try:
            yield ecu, bus
        finally:
            bus.shutdown()


@pytest.fixture
def listener(ecu_and_tester_bus) -> Iterator[can.BusABC]:
    """A third node on the same virtual channel: sees what the ECU sends."""
    bus = can.Bus(interface="virtual", channel=ecu_and_tester_bus[0].channel)
    try:
        yield bus
    finally:
        bus.shutdown()


def test_read_confirmed_dtc_counters_status_then_clear(ecu_and_tester_bus, listener) -> None:
    ecu, bus = ecu_and_tester_bus
    assert dtc_code(DtcKind.DAMPER, 0) == FL_DAMPER
    seen: list[can.Message] = []
    with connect(bus) as t:
        records = t.dtcs(0x08)  # confirmedDTC
        assert [(r.code, r.status) for r in records] == [(FL_DAMPER, CONFIRMED_WITH_LAMP)]
        assert records[0].as_dict()["dtc"] == "C1A00-92"
        assert records[0].as_dict()["kind"] == "damper" and records[0].as_dict()["corner"] == "FL"
        full = t.with_counters(records[0])
        assert (full.failed_cycles, full.passed_cycles, full.aging_cycles) == (1, 0, 0)
        assert full.occurrences == 1
        # the freeze frames: captured on the step after the worn windows (tick 1, no speed)
        frames = t.with_freeze_frames(records[0]).freeze_frames
        assert frames is not None and [f.record for f in frames] == [1, 2]
        fl = ecu.node.last_output.corners[0]
        for f in frames:
            assert (f.cycle, f.ticks, f.speed_raw) == (0, 1, 0xFFFF)
            assert (f.status.state, f.status.health_q15) == (fl.state, fl.health_q15)
            assert (f.body_counts, f.wheel_counts) == (2048, 2048)
        shown = t.with_freeze_frames(records[0]).as_dict()["freeze_frames"]
        assert shown[0]["record"] == "first" and shown[0]["speed_kph"] is None
        # reportSupportedDTC: 44 DTCs, 179 bytes, a multi-frame response with flow control
        supported = t.supported()
        assert tuple(r.code for r in supported) == DTC_CODES and len(DTC_CODES) == 44
        assert tuple(r.status for r in supported) == ecu.core.dtc.status_bytes()
        s = t.corner_status(0)
        out = ecu.node.last_output.corners[0]
        assert (s.state, s.health_q15, s.confidence_halfpct, s.vrel_rms_q6_mmps) == \
            (out.state, out.health_q15, out.confidence_halfpct, out.vrel_rms_q6_mmps)
        assert t.software_version().startswith("shockbench ")
        assert t.sensor_counts(3) == (2048, 2048, 0)  # +1 g at rest, no ride height
        assert t.cycle_time() == (0, 2, 0xFFFF)  # two steps of the first cycle, no speed
        from tools.cmd_diag import _status, _text  # what `shockbench diag status` prints

        shown = _status(t, None)  # type: ignore[arg-type]
        assert (shown["operation_cycle"], shown["time_in_cycle_s"], shown["speed_kph"]) == \
            (0, 0.01, None)
        assert shown["corners"]["RR"]["body_counts"] == 2048
        assert shown["corners"]["FL"]["state"] == codec.damper_state_names()[out.state]
        assert _text("status", shown).splitlines()[0].endswith(
            "operation cycle 0 since the clear, 0.0 s in, - km/h")
        est = ecu.core.estimator
        est.ms_est_kg[2] = 512  # as a solve would leave them
        est.stop_frac_q15[2] = 4096
        load = t.corner_load(2)
        assert (load.load_estimate_kg, load.ride_load_kg, load.near_stop_q15) == (512, 0, 4096)
        assert load.ride_trusted == int(est.ride_trusted[2])
        t.clear(dtc_code(DtcKind.DAMPER, 1))  # one DTC: FR's, never failed; FL stays
        assert [r.code for r in t.dtcs(0x08)] == [FL_DAMPER]
        t.clear()
        assert t.dtcs(0xFF - CLEARED) == []
        assert t.with_freeze_frames(records[0]).freeze_frames == ()
        assert t.count(0x08) == 0
    # the clear went out as DTC_REPORT frames at once, lamp off, and was persisted
    deadline = time.monotonic() + 2
    while time.monotonic() < deadline:
        msg = listener.recv(0.05)
        if msg is not None and msg.arbitration_id == codec.message("DTC_REPORT").frame_id:
            seen.append(msg)
    reports = [codec.decode(m).signals for m in seen]
    fl = [r for r in reports if r["DTC_CODE"] == FL_DAMPER]
    assert fl and fl[-1]["DTC_STATUS"] == CLEARED and fl[-1]["AMBER_LAMP"] == 0
    assert ecu.saved, "the cleared memory was not persisted"
    restored = EcuCore(load_calibration(), ecu.saved[-1]).dtc
    assert restored.status_of(DtcKind.DAMPER, 0) == CLEARED


def test_control_dtc_setting_freezes_the_memory_until_the_session_ends(
        ecu_and_tester_bus) -> None:
    ecu, bus = ecu_and_tester_bus
    dtc = ecu.core.dtc
    fr = dtc_index(DtcKind.DAMPER, 1)
    with connect(bus) as t:
        with pytest.raises(udsoncan.exceptions.NegativeResponseException) as refused:
            t.dtc_setting(False)  # default session
        assert refused.value.response.code == 0x7F
        t.session(extended=True)
        t.dtc_setting(False)
        assert dtc.dtc_setting_on is False
        before = dtc.status_bytes()
        dtc.report(fr, Report.FAILED)  # as a monitor would, while the setting is off
        assert dtc.status_bytes() == before
        t.session(extended=False)  # back to default: DTC setting on again
        assert dtc.dtc_setting_on is True
        dtc.report(fr, Report.FAILED)
        assert dtc.status_bytes()[fr] & 0x01


def test_functional_tester_present_and_a_broken_transfer(ecu_and_tester_bus) -> None:
    ecu, bus = ecu_and_tester_bus
    bus.send(can.Message(arbitration_id=FUNCTIONAL_ID, data=bytes.fromhex("023E00CCCCCCCCCC"),
                         is_extended_id=False))
    bus.send(can.Message(arbitration_id=FUNCTIONAL_ID, data=bytes.fromhex("023101CCCCCCCCCC"),
                         is_extended_id=False))  # RoutineControl: no NRC to a functional one
    # a consecutive frame with no first frame before it: a transport error, counted
    bus.send(can.Message(arbitration_id=REQUEST_ID, data=bytes.fromhex("21AABBCCDDEEFF00"),
                         is_extended_id=False))
    answers = []
    deadline = time.monotonic() + 1.0
    while time.monotonic() < deadline:
        msg = bus.recv(0.05)
        if msg is not None and msg.arbitration_id == RESPONSE_ID:
            answers.append(bytes(msg.data))
    assert answers == [bytes.fromhex("027E00CCCCCCCCCC")]
    assert sum(ecu.endpoint.errors.values()) == 1
    with connect(bus) as t:  # the server still answers
        assert [r.code for r in t.dtcs(0x08)] == [FL_DAMPER]


def _diag(*argv: str, timeout_s: float = 30) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*SHOCKBENCH_CMD, "diag", *argv], cwd=REPO, capture_output=True,
                          text=True, timeout=timeout_s)


@pytest.mark.parametrize("firmware", ["python", pytest.param("c", marks=needs_cc)])
def test_diag_processes_read_and_clear_the_ecus_persisted_dtc(
        clean_can_env, monkeypatch, tmp_path: Path, firmware: str) -> None:  # noqa: F811
    """`shockbench ecu` restores a memory with the FL service damper confirmed;
    `shockbench diag` in other processes reads it, clears it; the clear survives a restart.
    With `--firmware c` the ECU is the C node, core and UDS server (ecu.c_node)."""

    store = tmp_path / "dtc.json"
    seeded = DtcManager()
    confirm_fl_damper(seeded)
    save_snapshot(store, seeded.snapshot())
    port = use_loopback_bus(monkeypatch)
    procs: dict[str, subprocess.Popen[bytes]] = {}
    try:
        start_bus(port, procs, tmp_path / "bus.log")
        procs["ecu"] = spawn(["ecu", "--dtc-store", str(store), "--firmware", firmware],
                             tmp_path / "ecu.log")
        wait_for(tmp_path / "ecu.log", "running on", procs["ecu"], 20)
        r = _diag("dtcs", "--json", "--counters", "--freeze-frames")
        assert r.returncode == 0, r.stderr
        rows = json.loads(r.stdout)["dtcs"]
        assert [(row["dtc"], row["corner"]) for row in rows] == [("C1A00-92", "FL")]
        assert {"confirmedDTC", "warningIndicatorRequested"} <= set(rows[0]["status_bits"])
        assert rows[0]["failed_cycles"] == 1  # the restart ended the stored cycle: a count
        # a memory stored without freeze frames (the DTC words alone) restores with none
        assert rows[0]["freeze_frames"] == [] and rows[0]["occurrences"] == 0
        r = _diag("dtcs", "--freeze-frames")
        assert r.returncode == 0 and "no freeze frame stored" in r.stdout, r.stdout + r.stderr
        # ECUReset: the ECU saves, restarts from its memory, and the DTC is still there
        r = _diag("reset")
        assert r.returncode == 0 and "ECU reset (hard)" in r.stdout, r.stdout + r.stderr
        wait_for(tmp_path / "ecu.log", "ECUReset 0x01: restarted", procs["ecu"], 20)
        r = _diag("dtcs", "--json")
        assert r.returncode == 0, r.stderr
        assert [row["dtc"] for row in json.loads(r.stdout)["dtcs"]] == ["C1A00-92"]
        stored = load_snapshot(store).snapshot  # the reset saved the freeze frames' words too
        assert stored is not None and len(stored) > DTC_SNAPSHOT_WORDS
        r = _diag("status")  # no sample yet: conditionsNotCorrect, named
        assert r.returncode == 1 and "ConditionsNotCorrect" in r.stderr.replace(" ", ""), \
            r.stderr
        r = _diag("clear", "--dtc", "C1A00-93")  # not a DTC of this ECU: refused, named
        assert r.returncode == 1 and "RequestOutOfRange" in r.stderr.replace(" ", ""), r.stderr
        r = _diag("clear", "--dtc", "C1A00-92")
        assert r.returncode == 0, r.stderr
        assert "DTC C1A00-92 cleared; 0 with a failed status bit" in r.stdout, r.stdout
        r = _diag("dtcs", "--json")
        assert r.returncode == 0 and json.loads(r.stdout)["dtcs"] == [], r.stdout + r.stderr
        assert stop_and_wait(procs["ecu"], tmp_path / "ecu.log", 15) == 0
        r = _diag("dtcs", "--timeout-s", "0.5")
        assert r.returncode == 1 and "no response" in r.stderr, r.stderr
    finally:
        terminate_all(procs.values())
    after = load_snapshot(store).snapshot
    assert after is not None
    assert EcuCore(load_calibration(), after).dtc.status_of(DtcKind.DAMPER, 0) & 0x08 == 0
    assert dtc_index(DtcKind.DAMPER, 0) == 0
