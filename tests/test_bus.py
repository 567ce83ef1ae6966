"""Bus layer: python-can options, the loopback remote bus, on-demand server, clean errors."""

from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import time
from pathlib import Path
from types import SimpleNamespace

import can
import numpy as np
import pytest

from dbc import bus as canbus
from dbc import codec
from dbc.e2e import E2EReceiver, E2EStatus
from plant.frames import iter_frames
from tools.cmd_bench import SHOCKBENCH_CMD

REPO = Path(__file__).resolve().parents[1]


free_port = canbus.free_port  # other test modules import it from here


def use_loopback_bus(monkeypatch: pytest.MonkeyPatch) -> int:
    """A free loopback port, selected for this test and its child processes through
    python-can's environment (CAN_INTERFACE remote, CAN_CHANNEL its URL)."""
    port = free_port()
    monkeypatch.setenv("CAN_INTERFACE", "remote")
    monkeypatch.setenv("CAN_CHANNEL", canbus.default_url(port))
    return port


def synthetic_result(n: int, seed: int = 1) -> SimpleNamespace:
    """SimResult-shaped test data: seeded int16 counts at 200 Hz."""
    rng = np.random.default_rng(seed)
    corners = ("fl", "fr", "rl", "rr")
    return SimpleNamespace(
        time_s=np.arange(n) / 200.0,
        speed_kph=np.full(n, 80.0),
        corners=corners,
        body_raw={c: rng.integers(-32768, 32767, n).astype(np.int16) for c in corners},
        wheel_raw={c: rng.integers(-32768, 32767, n).astype(np.int16) for c in corners},
    )


def parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    canbus.add_bus_arguments(parser)
    return parser.parse_args(argv)


@pytest.fixture
def clean_can_env(monkeypatch, tmp_path):
    """No python-can config from the environment or the home directory."""
    for var in ("CAN_INTERFACE", "CAN_CHANNEL", "CAN_BITRATE", "CAN_CONFIG"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.chdir(tmp_path)


@pytest.fixture
def loopback(monkeypatch, clean_can_env):
    """A remote bus server on a free loopback port, selected via python-can's env vars."""
    port = use_loopback_bus(monkeypatch)
    server = canbus.start_server_thread(port)
    try:
        yield port
    finally:
        canbus.stop_server(server)


def e2e_streams(received: list[can.Message]) -> dict[str, list[dict[str, int]]]:
    """Decoded signals per message name; asserts every frame is E2E-valid in its stream."""
    by_name: dict[str, list[dict[str, int]]] = {}
    receivers: dict[str, E2EReceiver] = {}
    for msg in received:
        decoded = codec.decode(msg)
        rx = receivers.setdefault(decoded.name, E2EReceiver(decoded.name))
        assert rx.check(msg.data) is E2EStatus.OK, decoded.name
        by_name.setdefault(decoded.name, []).append(decoded.signals)
    return by_name


def check_stream(received: list[can.Message], n_ticks: int) -> None:
    """Every frame arrived, E2E-valid, counters and SAMPLE_TICK continuous per stream."""
    by_name = e2e_streams(received)
    for corner in ("FL", "FR", "RL", "RR"):
        ticks = [s["SAMPLE_TICK"] for s in by_name[f"ACCEL_{corner}"]]
        assert ticks == list(range(n_ticks))
    assert len(by_name["VEHICLE_SPEED"]) == (n_ticks + 3) // 4
    assert len(by_name["OPERATION_CYCLE"]) == (n_ticks + 19) // 20


def test_resolve_config_default_is_loopback_remote(clean_can_env) -> None:
    config = canbus.resolve_config(parse([]))
    assert config["interface"] == "remote"
    assert config["channel"] == f"ws://127.0.0.1:{canbus.DEFAULT_PORT}/"
    assert canbus.loopback_port(config) == canbus.DEFAULT_PORT


def test_resolve_config_follows_python_can(clean_can_env, monkeypatch, tmp_path) -> None:
    config = canbus.resolve_config(parse(["-i", "socketcan", "-c", "vcan0", "-b", "500000"]))
    assert (config["interface"], config["channel"], config["bitrate"]) == ("socketcan", "vcan0",
                                                                          500000)
    monkeypatch.setenv("CAN_INTERFACE", "virtual")
    monkeypatch.setenv("CAN_CHANNEL", "x")
    assert canbus.resolve_config(parse([]))["interface"] == "virtual"
    monkeypatch.delenv("CAN_INTERFACE")
    monkeypatch.delenv("CAN_CHANNEL")
    (tmp_path / ".canrc").write_text("[default]\ninterface = virtual\nchannel = fromfile\n")
    assert canbus.resolve_config(parse([]))["channel"] == "fromfile"
    assert canbus.loopback_port({"interface": "remote", "channel": "ws://10.0.0.1:5/"}) is None


def test_channel_without_interface_is_a_clear_error(clean_can_env) -> None:
    with pytest.raises(canbus.BusError, match="--channel vcan0 given without -i"):
        canbus.open_bus(parse(["-c", "vcan0"]))


def test_no_server_is_a_clear_error(clean_can_env) -> None:
    port = free_port()
    with pytest.raises(canbus.BusError, match=rf"127.0.0.1:{port}.*nothing listens"):
        canbus.open_bus(parse(["-i", "remote", "-c", canbus.default_url(port)]), autostart=False)


def test_frames_on_python_can_virtual_bus_single_process(clean_can_env) -> None:
    args = parse(["-i", "virtual", "-c", f"sb-test-{os.getpid()}"])
    tx = canbus.open_bus(args)
    rx = canbus.open_bus(args)
    try:
        n_ticks = 400
        for msg in iter_frames(synthetic_result(n_ticks)):
            tx.send(msg)
        received = []
        while (msg := rx.recv(0.2)) is not None:
            received.append(msg)
        check_stream(received, n_ticks)
    finally:
        tx.shutdown()
        rx.shutdown()


def test_loopback_remote_bus_carries_frames_in_order(loopback) -> None:
    tx = canbus.open_bus(parse([]), tx_only=True)
    rx = canbus.open_bus(parse([]))
    try:
        assert f"127.0.0.1:{loopback}" in rx.channel_info
        n_ticks = 600
        for msg in iter_frames(synthetic_result(n_ticks)):
            tx.send(msg)
        received = []
        while (msg := rx.recv(1.0)) is not None:
            received.append(msg)
        check_stream(received, n_ticks)
        rx.send(codec.encode("DTC_REPORT", {"AMBER_LAMP": 0, "DTC_INDEX": 0, "DTC_CODE": 0,
                                            "DTC_STATUS": 0, "DTC_TOTAL": 1}, 0))
        assert tx.recv(0.3) is None  # tx_only: filtered at the server
    finally:
        canbus.shutdown_quietly(tx)
        canbus.shutdown_quietly(rx)


def test_on_demand_server_in_process_and_bus_gone_error(clean_can_env, monkeypatch) -> None:
    port = use_loopback_bus(monkeypatch)
    assert not canbus.is_listening(port)
    a = canbus.open_bus(parse([]))  # finds no server: hosts one in a daemon thread
    server = canbus._hosted.pop(port)
    b = canbus.open_bus(parse([]))  # uses it
    try:
        a.send(can.Message(arbitration_id=0x123, data=b"\x01", is_extended_id=False))
        assert b.recv(2.0).arbitration_id == 0x123
        canbus.stop_server(server)
        with pytest.raises(canbus.BusError, match="CAN bus went away"):
            with canbus.bus_errors(b):
                deadline = time.monotonic() + 5
                while time.monotonic() < deadline:
                    b.recv(0.2)
    finally:
        canbus.shutdown_quietly(a)
        canbus.shutdown_quietly(b)


def test_bus_command_serves_and_stops_on_sigterm(clean_can_env, monkeypatch) -> None:
    port = free_port()
    proc = subprocess.Popen(
        [*SHOCKBENCH_CMD, "bus", "--port", str(port)],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        canbus.wait_listening(port, timeout_s=15)
        args = parse(["-i", "remote", "-c", canbus.default_url(port)])
        a = canbus.open_bus(args, autostart=False)
        b = canbus.open_bus(args, autostart=False)
        a.send(can.Message(arbitration_id=0x100, data=bytes(8), is_extended_id=False))
        assert b.recv(2.0).arbitration_id == 0x100
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=10)
        assert proc.returncode == 0, err
        assert "127.0.0.1 only" in out and "stopped" in out
        with pytest.raises(canbus.BusError, match="went away"):
            with canbus.bus_errors(b):
                for _ in range(20):
                    b.recv(0.1)
        canbus.shutdown_quietly(a)
        canbus.shutdown_quietly(b)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)


def test_bus_server_listens_on_loopback_only(clean_can_env) -> None:
    port = free_port()
    server = canbus.make_server(port)
    try:
        assert server.server_address[0] == "127.0.0.1"
    finally:
        server.server_close()
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        with pytest.raises(canbus.BusError, match="already in use"):
            canbus.make_server(busy.getsockname()[1])


def wait_stopped(proc: subprocess.Popen, timeout_s: float) -> None:
    """Block until the child has actually stopped: kill() only queues SIGSTOP, and a server
    still running when the close handshake goes out answers it at once."""
    deadline_s = time.monotonic() + timeout_s
    while time.monotonic() < deadline_s:
        pid, status = os.waitpid(proc.pid, os.WNOHANG | os.WUNTRACED)
        if pid == proc.pid:
            assert os.WIFSTOPPED(status), f"the bus server exited (wait status {status})"
            return
        time.sleep(0.01)
    raise AssertionError(f"the bus server (pid {proc.pid}) did not stop within {timeout_s} s")


def test_shutdown_of_a_remote_bus_is_bounded_when_the_server_stalls(clean_can_env) -> None:
    """A server that never answers the close handshake (here: stopped with SIGSTOP) must not
    hang the client: python-can-remote's own RemoteBus.shutdown would wait forever."""
    port = free_port()
    proc = subprocess.Popen([*SHOCKBENCH_CMD, "bus", "--port", str(port)], cwd=REPO,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        canbus.wait_listening(port, timeout_s=15)
        bus = canbus.open_bus(parse(["-i", "remote", "-c", canbus.default_url(port)]),
                              autostart=False)
        proc.send_signal(signal.SIGSTOP)
        wait_stopped(proc, timeout_s=10.0)
        t0_s = time.monotonic()
        canbus.shutdown_quietly(bus, close_timeout_s=1.0)
        elapsed_s = time.monotonic() - t0_s
        assert 0.9 <= elapsed_s < 3.0  # waited for the reply, then gave up
        assert bus.socket.fileno() == -1  # the socket is closed even without the reply
    finally:
        proc.send_signal(signal.SIGCONT)
        proc.terminate()
        proc.wait(10)
