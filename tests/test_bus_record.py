"""`shockbench record`: python-can writers by suffix; SIGTERM loses nothing received."""

from __future__ import annotations

import subprocess
import time
from pathlib import Path

import can
import pytest

from dbc import bus as canbus
from dbc import codec
from plant.frames import iter_frames
from tests.test_bus import clean_can_env, free_port, loopback, synthetic_result  # noqa: F401
from tools.cli import main
from tools.cmd_bench import SHOCKBENCH_CMD

REPO = Path(__file__).resolve().parents[1]


def _start_record(path: Path) -> subprocess.Popen[str]:
    proc = subprocess.Popen(
        [*SHOCKBENCH_CMD, "record", "-o", str(path)],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    assert proc.stdout is not None
    line = proc.stdout.readline()  # printed once the bus is open
    assert "recording" in line, (line, proc.stderr.read() if proc.poll() is not None else "")
    return proc


@pytest.mark.parametrize("suffix", [".log", ".asc", ".blf"])
def test_record_survives_sigterm(loopback, tmp_path, suffix) -> None:  # noqa: F811
    path = tmp_path / f"rec{suffix}"
    proc = _start_record(path)
    tx = canbus.open_bus(None, tx_only=True)
    try:
        sent = list(iter_frames(synthetic_result(250)))
        for msg in sent:
            tx.send(msg)
        time.sleep(0.5)
        proc.terminate()  # SIGTERM
        out, err = proc.communicate(timeout=15)
        assert proc.returncode == 0, err
        assert f"{len(sent)} frames written" in out
    finally:
        canbus.shutdown_quietly(tx)
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)
    got = list(can.LogReader(path))
    assert [(m.arbitration_id, bytes(m.data)) for m in got] == [
        (m.arbitration_id, bytes(m.data)) for m in sent]
    for m in got:
        codec.decode(m)  # every frame E2E-valid


def test_record_count_in_process(loopback, tmp_path) -> None:  # noqa: F811
    # --count stops by itself; frames sent from a thread while main() records
    import threading

    path = tmp_path / "c.log"
    tx = canbus.open_bus(None, tx_only=True)

    def send_later() -> None:
        time.sleep(0.5)
        for msg in iter_frames(synthetic_result(10)):
            tx.send(msg)

    sender = threading.Thread(target=send_later)
    sender.start()
    try:
        assert main(["record", "-o", str(path), "--count", "43", "--duration", "10"]) == 0
    finally:
        sender.join()
        canbus.shutdown_quietly(tx)
    assert len(list(can.LogReader(path))) == 43


def test_record_bad_arguments(loopback, tmp_path, capsys) -> None:  # noqa: F811
    assert main(["record", "-o", str(tmp_path / "x.log"), "--count", "0"]) == 2
    assert "--count 0 must be > 0" in capsys.readouterr().err
    assert main(["record", "-o", str(tmp_path / "x.unknownsuffix"), "--duration", "0.1"]) == 2
    assert "x.unknownsuffix" in capsys.readouterr().err
    assert main(["record", "-o", str(tmp_path / "nodir" / "x.log"), "--duration", "0.1"]) == 2


def test_unknown_suffix_shuts_the_bus_down(tmp_path) -> None:
    """The bus opened before the bad file name is closed: the error is the only line."""
    proc = subprocess.run(
        [*SHOCKBENCH_CMD, "record", "-o", str(tmp_path / "x.unknownsuffix"), "--duration", "0.1",
         "-i", "virtual", "-c", "record-bad-suffix"],
        capture_output=True, text=True, timeout=60, cwd=Path(__file__).resolve().parents[1],
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "No write support" in lines[0]
