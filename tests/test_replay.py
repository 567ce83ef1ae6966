"""`shockbench replay`: the live ECU's processing over logs, counts, JSON, errors."""

from __future__ import annotations

import json
import time
from pathlib import Path
from types import SimpleNamespace
from typing import NamedTuple

import can
import numpy as np
import pytest

from dbc import codec, load_database
from ecu.core.dtc import DtcKind, dtc_code
from ecu.node import EcuNode
from plant.frames import iter_frames
from tools import cli
from tools.replay import Replayer, build_core, dtc_name, replay_file

FIXTURES = Path(__file__).resolve().parent / "fixtures"
CORE_KEYS = {"health_pct", "state", "service_damper", "confirmed_at_s", "distance_km"}


def synthetic(n: int, speed_kph: float = 50.0, seed: int = 3) -> SimpleNamespace:
    rng = np.random.default_rng(seed)
    corners = ("fl", "fr", "rl", "rr")
    return SimpleNamespace(
        time_s=np.arange(n) / 200.0, speed_kph=np.full(n, speed_kph), corners=corners,
        body_raw={c: (2048 + rng.integers(-200, 200, n)).astype(np.int16) for c in corners},
        wheel_raw={c: (2048 + rng.integers(-2000, 2000, n)).astype(np.int16) for c in corners},
    )


def run_json(path: Path, capsys: pytest.CaptureFixture[str]) -> dict:
    assert cli.main(["replay", str(path), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_json_counts_on_mixed_candump(capsys: pytest.CaptureFixture[str]) -> None:
    doc = run_json(FIXTURES / "mixed.log", capsys)
    # mixed.log: 60 good plant frames (+1 ACCEL_FL with a broken CRC), 5 frames of ids the
    # DBC does not know, 2 error frames, 4 malformed lines (see make_fixtures.py)
    assert doc["frames_read"] == 68
    assert doc["malformed_lines"] == 4
    assert doc["e2e_errors"] == 1
    assert doc["frames_used"] == 60
    assert doc["unknown_frames"] == 5
    assert doc["error_frames"] == 2
    assert doc["timestamps_backwards"] == 1
    assert set(doc["corners"]) == {"FL", "FR", "RL", "RR"}
    for corner in doc["corners"].values():
        assert set(corner) >= CORE_KEYS
        assert corner["service_damper"] is False and corner["confirmed_at_s"] is None
    assert all({"code", "status"} <= set(d) for d in doc["dtcs"])


@pytest.mark.parametrize("name", ["foreign.log", "foreign.trc"])
def test_foreign_logs_give_no_estimate_and_no_dtc(name: str,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    doc = run_json(FIXTURES / name, capsys)
    assert doc["frames_read"] == 49 and doc["malformed_lines"] == 0
    assert doc["e2e_errors"] == 1  # id 0x100 from another car: fails E2E
    assert doc["frames_used"] == 0
    assert doc["unknown_frames"] == 48
    assert doc["corners"] == {} and doc["dtcs"] == []


@pytest.mark.parametrize("suffix", [".log", ".asc", ".blf", ".trc"])
def test_every_format_replays_to_the_same_outputs(suffix: str) -> None:
    ref = replay_file(FIXTURES / "short.log", keep_outputs=True)
    got = replay_file(FIXTURES / f"short{suffix}", keep_outputs=True)
    # independent count: every frame of the fixture that the plant sends, per the DBC, read
    # by python-can's own reader (the fixture holds only valid plant frames)
    plant_ids = {m.frame_id for m in load_database().messages if "PLANT" in m.senders}
    n_plant = sum(m.arbitration_id in plant_ids for m in can.LogReader(FIXTURES / "short.log"))
    assert n_plant > 100
    assert got.frames_used == ref.frames_used == n_plant
    assert [bytes(m.data) for m in got.outputs] == [bytes(m.data) for m in ref.outputs]
    assert len(ref.outputs) > 0


def test_no_readable_frame_is_a_one_line_error(capsys: pytest.CaptureFixture[str],
                                               tmp_path: Path) -> None:
    assert cli.main(["replay", str(FIXTURES / "garbage.log")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0
    assert "garbage.log" in err and "line 1" in err and "no readable CAN frame" in err
    empty = tmp_path / "empty.log"
    empty.write_text("")
    assert cli.main(["replay", str(empty)]) == 2
    assert "empty" in capsys.readouterr().err
    assert cli.main(["replay", str(tmp_path / "missing.asc")]) == 2
    assert "no such file" in capsys.readouterr().err
    odd = tmp_path / "frames.xyz"
    odd.write_text("x")
    assert cli.main(["replay", str(odd)]) == 2
    assert "unknown log format" in capsys.readouterr().err


def test_summary_text_and_plot(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    png = tmp_path / "health.png"
    assert cli.main(["replay", str(FIXTURES / "short.log"), "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "172 frames read" in out and "FL" in out and "RR" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_replay_equals_node_fed_directly_and_ignores_timestamps() -> None:
    """Same outputs as an EcuNode fed the same frames; reordered timestamps change nothing."""
    frames = list(iter_frames(synthetic(400)))
    sent: list[can.Message] = []
    node = EcuNode(build_core(), sent.append, warn=lambda text: None)
    for f in frames:
        node.on_frame(f)
    node.finish()
    rng = np.random.default_rng(5)
    jittered = [can.Message(timestamp=f.timestamp + float(rng.uniform(-0.004, 0.004)),
                            arbitration_id=f.arbitration_id, is_extended_id=False,
                            data=f.data) for f in frames]
    replayer = Replayer(build_core(), keep_outputs=True)
    replayer.feed_all(jittered)
    result = replayer.finish()
    backwards = sum(b.timestamp < a.timestamp for a, b in zip(jittered, jittered[1:], strict=False))
    assert backwards > 0
    assert [bytes(m.data) for m in result.outputs] == [bytes(m.data) for m in sent]
    assert result.frames_used == len(frames)


# ---- behaviour that needs a scripted core (the summary logic, the idle flush) ---------------

class Status(NamedTuple):
    state: int
    health_q15: int
    confidence_halfpct: int
    saturation_count: int
    vrel_rms_q6_mmps: int


class ScriptedCore:
    """RR's service-damper DTC is confirmed (status 0x2F) from tick `worn_from` on; RR is
    WORN at 62.5 % health, the others OK at 100 %. Records the inputs it is given."""

    CODES = tuple(dtc_code(DtcKind.DAMPER, c) for c in range(4))

    def __init__(self, worn_from: int = 300) -> None:
        self.worn_from = worn_from
        self.inputs: list = []

    def step(self, inp):  # noqa: ANN001, ANN201
        self.inputs.append(inp)
        worn = inp.tick >= self.worn_from
        corners = tuple(Status(2, 32768, 200, 0, 0) for _ in range(3)) + (
            Status(3 if worn else 2, 20480 if worn else 32768, 200, 0, 0),)
        status = (0x50, 0x50, 0x50, 0x2F if worn else 0x50)
        return SimpleNamespace(corners=corners, dtc_codes=self.CODES, dtc_status=status,
                               amber_lamp=worn)

    def start_operation_cycle(self) -> None:
        pass

    def dtc_snapshot(self) -> tuple[int, ...]:
        return ()


def test_confirmed_time_and_distance() -> None:
    frames = list(iter_frames(synthetic(600, speed_kph=72.0)))
    for f in frames:
        f.timestamp += 1000.0
    replayer = Replayer(ScriptedCore(worn_from=300))
    replayer.feed_all(frames)
    doc = replayer.finish().as_json()
    rr = doc["corners"]["RR"]
    assert rr["service_damper"] is True
    assert rr["state"] == "WORN" and rr["health_pct"] == pytest.approx(62.5)
    # tick 300 is sampled 1.5 s after the first frame. Distance counts the speed the ECU
    # knew: tick 0 is stepped before the first VEHICLE_SPEED frame (sent after the tick's
    # ACCEL frames), so ticks 1..300 at 72 km/h = 20 m/s
    assert rr["confirmed_at_s"] == pytest.approx(1.5)
    assert rr["distance_km"] == pytest.approx(300 * 0.005 * 20.0 / 1000.0)
    assert doc["corners"]["FL"] == {"health_pct": 100.0, "state": "OK", "service_damper": False,
                                    "confirmed_at_s": None, "distance_km": None}
    rr_dtc = [d for d in doc["dtcs"] if d["code"] == dtc_name(dtc_code(DtcKind.DAMPER, 3))]
    assert rr_dtc and rr_dtc[0]["status"] == 0x2F and rr_dtc[0]["confirmed"]
    assert dtc_name(dtc_code(DtcKind.DAMPER, 3)) == "C1A03-92"
    assert doc["amber_lamp"] is True
    assert doc["distance_km"] == pytest.approx(599 * 0.005 * 20.0 / 1000.0)


def test_pause_in_the_log_releases_pending_ticks_like_the_live_receive_timeout() -> None:
    """RL and RR of tick 10 arrive 0.5 s late: the live ECU (no frame for IDLE_FLUSH_S)
    steps tick 10 without them and later counts them late; so must the replay."""
    frames = list(iter_frames(synthetic(40)))
    late = [f for f in frames if codec.decode(f).signals.get("SAMPLE_TICK") == 10
            and f.arbitration_id in (0x102, 0x103)]
    rest = [f for f in frames if f not in late]
    cut = rest.index(next(f for f in rest if f.arbitration_id == 0x101
                          and codec.decode(f).signals["SAMPLE_TICK"] == 10)) + 1
    # the speed frame of tick 8 (20 ms cycle) stays where it was
    reordered = rest[:cut] + late + rest[cut:]
    for f in reordered[cut:]:
        f.timestamp += 0.5
    core = ScriptedCore()
    replayer = Replayer(core)
    replayer.feed_all(reordered)
    result = replayer.finish()
    ok = {i.tick: i.sample_ok for i in core.inputs}
    assert ok[10] == (True, True, False, False)
    assert sum(not all(v) for v in ok.values()) == 1
    assert result.node["late_frames"] == 2
    # without the pause the same frame order gives a complete tick 10
    for f in reordered[cut:]:
        f.timestamp -= 0.5
    core2 = ScriptedCore()
    replayer2 = Replayer(core2)
    replayer2.feed_all(reordered)
    replayer2.finish()
    assert all(all(i.sample_ok) for i in core2.inputs)


# ---- --realtime ------------------------------------------------------------------------------

def test_realtime_puts_the_log_on_the_bus_at_its_timing(capsys: pytest.CaptureFixture[str]
                                                        ) -> None:
    path = FIXTURES / "short.log"
    recorded = [m.timestamp for m in can.LogReader(path)]
    with can.Bus(interface="virtual", channel="replay-rt", receive_own_messages=False) as rx:
        t0 = time.perf_counter()
        assert cli.main(["replay", str(path), "--realtime", "-i", "virtual",
                         "-c", "replay-rt"]) == 0
        elapsed = time.perf_counter() - t0
        got = []
        while (msg := rx.recv(0.2)) is not None:
            got.append(msg)
    assert [bytes(m.data) for m in got] == [bytes(m.data) for m in can.LogReader(path)]
    span = recorded[-1] - recorded[0]
    arrival = [m.timestamp - got[0].timestamp for m in got]
    assert elapsed >= 0.9 * span
    assert arrival[-1] == pytest.approx(span, abs=0.05)  # recorded timing, not a burst
    assert "172 frames sent" in capsys.readouterr().err


def test_realtime_skips_error_frames_and_optionally_recorded_ecu_frames(tmp_path: Path) -> None:
    from tools.replay import play_realtime

    status = codec.encode("DAMPER_STATUS_FL", {"STATE": 2, "HEALTH": 30000, "CONFIDENCE": 0,
                                               "SATURATION_COUNT": 0, "VREL_RMS": 0}, 0, 1.0)
    accel = next(iter_frames(synthetic(1)))
    accel.timestamp = 1.01
    error = can.Message(timestamp=1.02, is_error_frame=True)
    path = tmp_path / "three.log"
    with can.Logger(path) as log:
        for m in (status, accel, error):
            log.on_message_received(m)
    with can.Bus(interface="virtual", channel="replay-skip") as tx, \
            can.Bus(interface="virtual", channel="replay-skip") as rx:
        played = play_realtime(path, tx, skip_ecu_outputs=True)
        got = [rx.recv(0.2)]
        assert rx.recv(0.1) is None
    assert (played.sent, played.skipped_ecu_outputs, played.skipped_error_frames) == (1, 1, 1)
    assert got[0] is not None and got[0].arbitration_id == accel.arbitration_id


def test_realtime_leaves_out_recorded_diagnostic_frames_unless_asked(tmp_path: Path) -> None:
    """A tester's recorded ClearDiagnosticInformation must not clear a live ECU."""
    from tools.replay import play_realtime

    accel = next(iter_frames(synthetic(1)))
    accel.timestamp = 1.0
    clear = can.Message(timestamp=1.01, arbitration_id=0x7A2, is_extended_id=False,
                        data=bytes.fromhex("0414FFFFFFCCCCCC"))
    answer = can.Message(timestamp=1.02, arbitration_id=0x7AA, is_extended_id=False,
                         data=bytes.fromhex("0154CCCCCCCCCCCC"))
    extended = can.Message(timestamp=1.03, arbitration_id=0x7A2, is_extended_id=True,
                           data=b"\x01")  # another network's 29-bit id: not ours
    path = tmp_path / "diag.log"
    with can.Logger(path) as log:
        for m in (accel, clear, answer, extended):
            log.on_message_received(m)
    for with_diagnostics, ids in ((False, [accel.arbitration_id, 0x7A2]),
                                  (True, [accel.arbitration_id, 0x7A2, 0x7AA, 0x7A2])):
        with can.Bus(interface="virtual", channel="replay-diag") as tx, \
                can.Bus(interface="virtual", channel="replay-diag") as rx:
            played = play_realtime(path, tx, with_diagnostics=with_diagnostics)
            got = []
            while (msg := rx.recv(0.1)) is not None:
                got.append(msg)
        assert [m.arbitration_id for m in got] == ids
        assert [m.is_extended_id for m in got][-1] is True
        assert played.skipped_diagnostics == (0 if with_diagnostics else 2)


def test_unknown_plot_format_is_a_one_line_error_before_the_replay(
        capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out = tmp_path / "health.txt"
    assert cli.main(["replay", str(FIXTURES / "short.log"), "--plot", str(out)]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert "\n" not in err and f"--plot {out}: unknown image format '.txt'" in err
    assert "png" in err and captured.out == "" and not out.exists()


def _write_frames(path: Path, result: SimpleNamespace, clock: float = 1.0,
                  pause_after_s: float | None = None, pause_s: float = 0.0) -> Path:
    """The plant's frames of `result`, stamped by a log clock running `clock` times as fast
    as the sensors' ticks, with an optional pause of the whole bus."""
    with can.Logger(path) as log:
        for m in iter_frames(result):
            t = m.timestamp
            if pause_after_s is not None and t > pause_after_s:
                t += pause_s
            m.timestamp = t * clock
            log.on_message_received(m)
    return path


@pytest.mark.parametrize("clock, pause, rate, warned", [
    (1.0, None, 200.0, False),
    (1.0, 5.0, 200.0, False),  # a 30 s pause: the median of the intervals ignores it
    (2.0, None, 100.0, True),  # 200 Hz ticks stamped 10 ms apart: samples taken at 100 Hz?
    (0.1, None, 2000.0, True),  # a bench run ten times faster than real time
])
def test_the_tick_rate_against_the_log_clock_is_measured_and_warned_about(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], clock: float,
        pause: float | None, rate: float, warned: bool) -> None:
    path = _write_frames(tmp_path / "run.log", synthetic(4000), clock, pause, 30.0)
    doc = run_json(path, capsys)
    assert doc["tick_rate_hz"] == pytest.approx(rate, rel=1e-3)
    assert bool(doc["warnings"]) is warned
    if warned:
        assert doc["warnings"][0].startswith(f"SAMPLE_TICK advances {rate:.4g} times per "
                                             f"second of log time, not 200")
        assert cli.main(["replay", str(path)]) == 0
        assert "  warning: SAMPLE_TICK advances" in capsys.readouterr().out


def test_a_log_too_short_to_tell_its_tick_rate_gives_none(
        capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    doc = run_json(_write_frames(tmp_path / "short.log", synthetic(150), 2.0), capsys)
    assert doc["tick_rate_hz"] is None and doc["warnings"] == []
