"""A live run recorded, then replayed: the replay's ECU frames are bit-identical to the live
ECU's. Bus, ECU, recorder and plant run as separate `shockbench` processes on a loopback
bus; the recorded log holds the plant's frames and every frame the live ECU sent."""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

import pytest

from tests.test_bus import clean_can_env, use_loopback_bus  # noqa: F401
from tests.test_processes import spawn, start_bus, terminate_all, wait_for
from tools import cli
from tools.replay import replay_file
from tools.replay.engine import DTC_ID, STATUS_IDS


def stop(proc: subprocess.Popen[bytes], log: Path) -> None:
    proc.terminate()
    assert proc.wait(15) == 0, log.read_text()


@pytest.mark.timeout(120)
def test_replay_of_a_recorded_live_run_is_bit_identical(
        clean_can_env, monkeypatch, tmp_path: Path,  # noqa: F811
        capsys: pytest.CaptureFixture[str]) -> None:
    port = use_loopback_bus(monkeypatch)
    log = tmp_path / "run.log"
    procs: dict[str, subprocess.Popen[bytes]] = {}
    try:
        start_bus(port, procs, tmp_path / "bus.txt")
        procs["record"] = spawn(["record", "-o", str(log)], tmp_path / "record.txt")
        wait_for(tmp_path / "record.txt", "recording", procs["record"], 20)
        procs["ecu"] = spawn(["ecu", "--no-persist"], tmp_path / "ecu.txt")
        wait_for(tmp_path / "ecu.txt", "running on", procs["ecu"], 20)
        time.sleep(0.5)
        plant = spawn(["plant", "--duration-s", "4", "--speedup", "2", "--road", "C",
                       "--speed-kph", "80", "--health", "FL=0.7"], tmp_path / "plant.txt")
        procs["plant"] = plant
        assert plant.wait(60) == 0, (tmp_path / "plant.txt").read_text()
        time.sleep(1.0)  # the ECU's ignition-off report reaches the recorder
        stop(procs["ecu"], tmp_path / "ecu.txt")  # sends its final report
        time.sleep(0.5)
        stop(procs["record"], tmp_path / "record.txt")
    finally:
        terminate_all(procs.values())

    result = replay_file(log, keep_outputs=True, keep_recorded=True)
    live = [(m.arbitration_id, bytes(m.data)) for m in result.recorded_outputs]
    replayed = [(m.arbitration_id, bytes(m.data)) for m in result.outputs]
    # the batch engine (auto streams a log this small): the same frames and log times
    batch = replay_file(log, keep_outputs=True, engine="batch")
    assert [(m.arbitration_id, bytes(m.data), m.timestamp) for m in batch.outputs] == [
        (m.arbitration_id, bytes(m.data), m.timestamp) for m in result.outputs]
    n_status = sum(1 for arb, _ in live if arb in STATUS_IDS)
    n_dtc = sum(1 for arb, _ in live if arb == DTC_ID)
    assert n_status >= 4 * (4 * 200 // 20)  # every 100 ms of sample time, 4 corners
    assert n_dtc > 0
    assert result.node["ticks"] == 4 * 200
    assert result.e2e_errors == 0 and result.stats.malformed_lines == 0
    assert replayed == live  # every DAMPER_STATUS and DTC_REPORT frame, in order
    # the CLI's own check says the same
    assert cli.main(["replay", str(log), "--check-recorded", "--json"]) == 0
    check = json.loads(capsys.readouterr().out)["recorded_check"]
    assert check["identical"] and check["compared"] == len(live) == check["replayed"]
