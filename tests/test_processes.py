"""Bus, plant, ECU and dashboard as separate OS processes over the loopback bus."""

from __future__ import annotations

import signal
import subprocess
import threading
import time
from collections.abc import Iterable
from pathlib import Path

import can

from dbc import bus as canbus
from tests.test_bus import clean_can_env, e2e_streams, use_loopback_bus  # noqa: F401
from tools.cmd_bench import SHOCKBENCH_CMD

REPO = Path(__file__).resolve().parents[1]


def spawn(argv: list[str], log: Path) -> subprocess.Popen[bytes]:
    out = log.open("w")
    return subprocess.Popen([*SHOCKBENCH_CMD, *argv], cwd=REPO, stdout=out, stderr=out,
                            stdin=subprocess.DEVNULL)


def terminate_all(procs: Iterable[subprocess.Popen[bytes]]) -> None:
    """Stop the children still running: SIGTERM, then SIGKILL after 5 s."""
    for proc in procs:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)


def stop_and_wait(proc: subprocess.Popen[bytes], log: Path, timeout_s: float) -> int:
    """SIGTERM, then the exit code; on a hang, the log with every thread's stack (SIGUSR1)."""
    proc.terminate()
    try:
        return proc.wait(timeout_s)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGUSR1)  # tools.cli registers faulthandler on it
        time.sleep(1.0)
        raise AssertionError(f"{log.name}: no exit {timeout_s:g} s after SIGTERM:\n"
                             f"{log.read_text()}") from None


def wait_for(log: Path, marker: str, proc: subprocess.Popen[bytes], timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while marker not in log.read_text():
        assert proc.poll() is None, f"{log.name} exited early:\n{log.read_text()}"
        assert time.monotonic() < deadline, f"{log.name}: no {marker!r}:\n{log.read_text()}"
        time.sleep(0.05)


def start_bus(port: int, procs: dict[str, subprocess.Popen[bytes]], log: Path) -> None:
    """`shockbench bus --port port` as procs["bus"], once it serves (its output in log)."""
    procs["bus"] = spawn(["bus", "--port", str(port)], log)
    wait_for(log, "serving", procs["bus"], 20)


def test_bus_plant_ecu_dash_processes(clean_can_env, monkeypatch, tmp_path) -> None:  # noqa: F811
    port = use_loopback_bus(monkeypatch)
    procs: dict[str, subprocess.Popen[bytes]] = {}
    received: list[can.Message] = []
    bus = None
    stop = threading.Event()
    try:
        start_bus(port, procs, tmp_path / "bus.log")
        bus = canbus.open_bus(None, autostart=False)

        def listen() -> None:
            while not stop.is_set():
                msg = bus.recv(0.1)
                if msg is not None:
                    received.append(msg)

        listener = threading.Thread(target=listen, daemon=True)
        listener.start()
        procs["ecu"] = spawn(["ecu", "--dtc-store", str(tmp_path / "dtc.json")],
                             tmp_path / "ecu.log")
        wait_for(tmp_path / "ecu.log", "running on", procs["ecu"], 20)
        procs["dash"] = spawn(["dash", "--plain"], tmp_path / "dash.log")
        time.sleep(1.0)
        n_ticks = 3 * 200
        plant = spawn(["plant", "--duration-s", "3", "--speedup", "3", "--road", "C",
                       "--speed-kph", "80", "--health", "FL=0.7"], tmp_path / "plant.log")
        procs["plant"] = plant
        assert plant.wait(25) == 0, (tmp_path / "plant.log").read_text()
        time.sleep(1.0)  # let the last frames and the ECU's final report arrive
        for name in ("ecu", "dash"):
            log = tmp_path / f"{name}.log"
            assert stop_and_wait(procs[name], log, 15) == 0, log.read_text()
        stop.set()
        listener.join(5)
    finally:
        stop.set()
        canbus.shutdown_quietly(bus)
        terminate_all(procs.values())

    # every plant frame arrived, E2E-valid, counters and SAMPLE_TICK continuous per stream
    streams = e2e_streams(received)
    for corner in ("FL", "FR", "RL", "RR"):
        assert [s["SAMPLE_TICK"] for s in streams[f"ACCEL_{corner}"]] == list(range(n_ticks))
    assert len(streams["VEHICLE_SPEED"]) == n_ticks // 4
    assert [s["IGNITION"] for s in streams["OPERATION_CYCLE"]] == [1] * (n_ticks // 20) + [0]
    # one DAMPER_STATUS per corner per 100 ms of sample time, plus the ignition-off report
    for corner in ("FL", "FR", "RL", "RR"):
        assert len(streams[f"DAMPER_STATUS_{corner}"]) >= n_ticks // 20
    assert "DTC_REPORT" in streams
    assert (tmp_path / "dash.log").read_text().strip()
    assert "ProcessLookupError" not in (tmp_path / "bus.log").read_text()


def test_bench_json(clean_can_env, monkeypatch, tmp_path) -> None:  # noqa: F811
    import json

    port = use_loopback_bus(monkeypatch)
    proc = subprocess.run(
        [*SHOCKBENCH_CMD, "bench", "--no-dash", "--json", "--duration-s", "6", "--speedup", "4",
         "--run-dir", str(tmp_path / "run")],
        cwd=REPO, capture_output=True, text=True, timeout=60,
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert set(summary["corners"]) == {"FL", "FR", "RL", "RR"}
    for v in summary["corners"].values():
        assert v["state"] is not None and isinstance(v["service_damper"], bool)
    assert not canbus.is_listening(port)  # the bench's bus child is gone


def _bench(tmp_path: Path, *extra: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [*SHOCKBENCH_CMD, "bench", "--no-dash", "--json", "--run-dir", str(tmp_path / "run"),
         *extra], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_bench_stops_everything_when_a_child_fails(clean_can_env, monkeypatch,  # noqa: F811
                                                   tmp_path) -> None:
    port = use_loopback_bus(monkeypatch)
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    proc = _bench(tmp_path, "--calibration", str(bad), "--duration-s", "5")
    try:
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1
    assert "ecu exited with code 2" in err and "stopping all children" in err
    assert "Traceback" not in err
    assert not canbus.is_listening(port)  # the bus child was stopped too


def test_bench_sigint_stops_children(clean_can_env, monkeypatch, tmp_path) -> None:  # noqa: F811
    import signal

    port = use_loopback_bus(monkeypatch)
    proc = _bench(tmp_path, "--duration-s", "600", "--speedup", "1")
    try:
        deadline = time.monotonic() + 30
        while not (tmp_path / "run" / "plant.log").exists():
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.1)
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "interrupted: stopping all children" in err
    assert not canbus.is_listening(port)
    assert "stopped" in (tmp_path / "run" / "ecu.log").read_text()


def test_bench_missing_calibration_is_exit_2_before_any_child(
        tmp_path, capsys) -> None:
    from tools.cli import main

    missing = tmp_path / "none.json"
    assert main(["bench", "--no-dash", "--calibration", str(missing), "--duration-s", "1",
                 "--run-dir", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"shockbench bench: error: --calibration {missing}: no such file"
    assert not (tmp_path / "run").exists()  # nothing was started


def test_bench_relative_paths_mean_the_callers_directory(clean_can_env, monkeypatch,  # noqa: F811
                                                         tmp_path) -> None:
    """The children run in the repo root; relative --calibration / --run-dir still name files
    in the directory the bench was started from."""
    port = use_loopback_bus(monkeypatch)
    (tmp_path / "bad.json").write_text("{not json")
    proc = subprocess.run(
        [*SHOCKBENCH_CMD, "bench", "--no-dash", "--json", "--run-dir", "run",
         "--calibration", "bad.json", "--duration-s", "2"],
        cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1  # the ECU child rejected the (found) calibration
    ecu_log = (tmp_path / "run" / "ecu.log").read_text()
    assert f"calibration {tmp_path / 'bad.json'}:" in ecu_log and "no such file" not in ecu_log
    assert str(tmp_path / "run" / "dtc.json") in ecu_log
    assert not canbus.is_listening(port)
