"""`shockbench dash --plain` on a python-can virtual bus, fed a scripted frame sequence."""

from __future__ import annotations

import json
import re
import socket
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import can
import pytest

from dbc import bus as dbc_bus
from tests.dashboard_frames import corrupted, damper_status, dtc_report
from tools.cli import main

LINE = re.compile(r"^\[\s*(\d+\.\d{3})\] (\w+)\s+(.*)$")


def _script() -> list[can.Message]:
    full = 1 << 15
    return [
        damper_status("FL", "LEARNING", full, 0),
        damper_status("FL", "OK", round(full * 0.995), 1),  # +-0.5 point: no health line
        damper_status("FL", "WORN", round(full * 0.70), 2),
        dtc_report(0, 0x5A0064, 0x50, 0),
        dtc_report(1, 0x5A0064, 0xAF, 1),
        corrupted(damper_status("FR", "OK", full, 0)),
    ]


@pytest.fixture
def bus_opened(monkeypatch: pytest.MonkeyPatch) -> threading.Event:
    """Set once the dashboard has opened its bus (frames sent before that would be lost)."""
    opened = threading.Event()
    real_open = dbc_bus.open_bus

    def open_and_signal(*args, **kwargs):  # type: ignore[no-untyped-def]
        bus = real_open(*args, **kwargs)
        opened.set()
        return bus

    monkeypatch.setattr(dbc_bus, "open_bus", open_and_signal)
    return opened


def test_plain_lines_for_scripted_frames(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], bus_opened: threading.Event
) -> None:
    channel = f"dash-cli-{uuid.uuid4().hex}"
    summary_path = tmp_path / "summary.json"

    def send() -> None:
        assert bus_opened.wait(10.0)
        with can.Bus(interface="virtual", channel=channel) as tx:
            for msg in _script():
                tx.send(msg)

    sender = threading.Thread(target=send)
    sender.start()
    argv = ["dash", "-i", "virtual", "-c", channel, "--plain", "--duration-s", "0.8"]
    code = main([*argv, "--summary-json", str(summary_path)])
    sender.join()
    assert code == 0
    out = capsys.readouterr().out.splitlines()
    events = [LINE.match(line) for line in out if LINE.match(line)]
    assert [(m.group(2), m.group(3)) for m in events] == [  # type: ignore[union-attr]
        ("state", "state FL - -> LEARNING"),
        ("health", "health FL - -> 100.0%"),
        ("state", "state FL LEARNING -> OK"),
        ("state", "state FL OK -> WORN"),
        ("health", "health FL 100.0% -> 70.0%"),
        ("lamp", "SERVICE DAMPER lamp OFF"),
        (
            "dtc",
            "DTC C1A00-64 status 0x50 [testNotCompletedSinceLastClear, "
            "testNotCompletedThisOperationCycle]",
        ),
        ("lamp", "SERVICE DAMPER lamp ON"),
        (
            "dtc",
            "DTC C1A00-64 status 0x50 -> 0xAF +testFailed +testFailedThisOperationCycle "
            "+pendingDTC +confirmedDTC +testFailedSinceLastClear +warningIndicatorRequested "
            "-testNotCompletedSinceLastClear -testNotCompletedThisOperationCycle",
        ),
        ("e2e", "E2E error DAMPER_STATUS_FR: CRC mismatch (counter 0)"),
    ]
    times = [float(m.group(1)) for m in events]  # type: ignore[union-attr]
    assert times == sorted(times) and times[0] == 0.0
    assert "summary: SERVICE DAMPER lamp ON" in out
    assert "summary: FL WORN health 70.0% confidence 90.0%" in out
    summary = json.loads(summary_path.read_text())
    assert summary["frames_total"] == 6
    assert summary["amber_lamp"] is True
    assert summary["e2e_errors"] == {"DAMPER_STATUS_FR": 1}
    assert summary["corners"]["FL"]["state"] == "WORN"
    assert summary["corners"]["FR"] is None
    assert summary["dtcs"][0]["code"] == "C1A00-64" and summary["dtcs"][0]["status"] == 0xAF
    assert summary["bus_lost"] is None


def test_rich_display_runs_and_summarises(capsys: pytest.CaptureFixture[str]) -> None:
    channel = f"dash-cli-{uuid.uuid4().hex}"
    assert main(["dash", "-i", "virtual", "-c", channel, "--duration-s", "0.3"]) == 0
    out = capsys.readouterr().out
    assert "SERVICE DAMPER" in out and "Dampers" in out
    assert "summary: 0 frames" in out.replace("0.0 s, ", "")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--duration-s", "-1"], "--duration-s must be positive"),
        (["--summary-json", "/nonexistent/dir/s.json"], "does not exist"),
        (["-i", "socketcan", "-c", "shockbench-nonexistent0"], "cannot open CAN bus"),
    ],
)
def test_bad_input_one_line_exit_2(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["dash", "--plain", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert (
        len(err.splitlines()) == 1 and message in err and err.startswith("shockbench dash: error:")
    )


def test_bus_going_away_is_one_line_and_exit_1(capsys: pytest.CaptureFixture[str]) -> None:
    """A real `shockbench bus` server process is killed under the dashboard."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    root = Path(__file__).resolve().parents[1]
    server = subprocess.Popen(
        [sys.executable, "-m", "tools.cli", "bus", "-p", str(port)],
        cwd=root,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        dbc_bus.wait_listening(port, timeout_s=15.0)
        killer = threading.Timer(0.5, server.terminate)
        killer.start()
        url = f"ws://127.0.0.1:{port}/"
        started = time.monotonic()
        code = main(["dash", "--plain", "-i", "remote", "-c", url, "--duration-s", "20"])
        elapsed_s = time.monotonic() - started
        killer.join()
    finally:
        server.kill()
        server.wait(timeout=10)
    assert code == 1
    assert elapsed_s < 10.0  # noticed promptly, not at the end of --duration-s
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("shockbench dash: error: CAN bus went away:")
    assert "summary: bus lost:" in captured.out
    assert re.search(r"^\[\s*\d+\.\d{3}\] bus_lost\s+bus lost: ", captured.out, re.M)


def test_bad_time_scale_leaves_no_open_bus() -> None:
    """Checked before the bus opens: only the error line, no 'not properly shut down'."""
    proc = subprocess.run(
        [sys.executable, "-m", "tools.cli", "dash", "--plain", "--time-scale", "0",
         "-i", "virtual", "-c", f"dash-{uuid.uuid4().hex}"],
        capture_output=True, text=True, timeout=60, cwd=Path(__file__).resolve().parents[1],
    )
    assert proc.returncode == 2
    assert proc.stderr.strip() == "shockbench dash: error: --time-scale must be positive, got 0"
