"""ecu.dtc_store: round trip, every kind of bad file gives a warning and a fresh memory, and a
writer killed with SIGKILL at random moments always leaves a loadable snapshot it wrote."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ecu.core import dtc as d
from ecu.core.dtc import DtcManager, Report
from ecu.dtc_store import load_manager, load_snapshot, save_snapshot

REPO = Path(__file__).resolve().parents[1]


def _snapshot_for(k: int) -> tuple[int, ...]:
    """A valid DtcManager snapshot that encodes the write number k (k < 2**16)."""
    snap = list(DtcManager().snapshot())
    for i in range(d.N_DTC):
        base = 3 + 5 * i
        snap[base] = (k + i) & 0xFF  # status byte
        snap[base + 2] = k & 0xFF  # failed cycles
        snap[base + 4] = (k >> 8) & 0xFF  # aging cycles
    return tuple(snap)


def _decode_k(snap: tuple[int, ...]) -> int:
    return snap[3 + 2] | (snap[3 + 4] << 8)


def test_round_trip_with_real_manager(tmp_path: Path) -> None:
    m = DtcManager()
    for _ in range(30):
        m.report(0, int(Report.PREFAILED))
    m.report(d.dtc_index(d.DtcKind.FRAME_LOST, 2), int(Report.FAILED))
    path = tmp_path / "dtc.json"
    save_snapshot(path, m.snapshot())
    res = load_snapshot(path)
    assert res.warning is None and res.snapshot == m.snapshot()
    restored, warning = load_manager(path)
    assert warning is None
    assert restored.status_bytes()[0] == (m.status_bytes()[0] & ~d.TFTOC) | d.TNCTOC  # power-up
    doc = json.loads(path.read_text())
    assert doc["version"] == 1 and isinstance(doc["crc32"], int)
    assert list(tmp_path.iterdir()) == [path]  # no temp file left behind


@pytest.mark.parametrize(
    "content, reason",
    [
        (None, "not found"),
        (b"", "not JSON"),
        (b"\xff\xfe garbage", "not JSON"),
        (b'{"format": "shockbench-dtc-snapshot", "version": 1, "crc32": 1, "snap', "not JSON"),
        (b"[1, 2, 3]", "not an object"),
        (b'{"format": "other", "version": 1}', "format"),
        (b'{"format": "shockbench-dtc-snapshot", "version": 9}', "version"),
        (b'{"format": "shockbench-dtc-snapshot", "version": 1, "crc32": 0}', "snapshot"),
        (b'{"format": "shockbench-dtc-snapshot", "version": 1, "crc32": 0, "snapshot": [1.5]}',
         "not an int"),
        (b'{"format": "shockbench-dtc-snapshot", "version": 1, "crc32": 0, "snapshot": [1]}',
         "CRC-32"),
    ],
)
def test_bad_file_gives_warning_and_fresh_memory(
    tmp_path: Path, content: bytes | None, reason: str, caplog: pytest.LogCaptureFixture
) -> None:
    path = tmp_path / "dtc.json"
    if content is not None:
        path.write_bytes(content)
    res = load_snapshot(path)
    assert res.snapshot is None and res.warning is not None and reason in res.warning
    assert "\n" not in res.warning and str(path) in res.warning
    assert reason in caplog.text
    m, warning = load_manager(path)
    assert warning and m.status_bytes() == (0x50,) * d.N_DTC


def test_bit_flip_is_caught_by_crc(tmp_path: Path) -> None:
    path = tmp_path / "dtc.json"
    save_snapshot(path, _snapshot_for(1234))
    doc = json.loads(path.read_text())
    doc["snapshot"][7] ^= 1
    path.write_text(json.dumps(doc))
    assert "CRC-32" in (load_snapshot(path).warning or "")


def test_snapshot_of_another_table_is_rejected_not_crashing(tmp_path: Path) -> None:
    path = tmp_path / "dtc.json"
    save_snapshot(path, (1, 3, 1, 0, 0, 0, 0, 0))
    m, warning = load_manager(path)
    assert warning and "does not fit" in warning
    assert m.status_bytes() == (0x50,) * d.N_DTC


def test_save_rejects_non_ints(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="word 1"):
        save_snapshot(tmp_path / "x.json", (1, 2.0, 3))  # type: ignore[arg-type]


_WRITER = """
import sys
sys.path.insert(0, {repo!r})
from tests.test_dtc_store import _snapshot_for
from ecu.dtc_store import save_snapshot
path = sys.argv[1]
k = int(sys.argv[2])
save_snapshot(path, _snapshot_for(k))
print("ready", flush=True)
while True:
    k = (k + 1) % 65536
    save_snapshot(path, _snapshot_for(k))
"""


def test_sigkill_during_writes_always_leaves_a_written_snapshot(tmp_path: Path) -> None:
    path = tmp_path / "dtc.json"
    rng = random.Random(20261212)
    script = _WRITER.format(repo=str(REPO))
    start_k = 0
    seen = []
    for _round in range(6):
        proc = subprocess.Popen(
            [sys.executable, "-c", script, str(path), str(start_k)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            cwd=str(REPO),
        )
        try:
            assert proc.stdout is not None
            line = proc.stdout.readline()
            assert line.strip() == b"ready", proc.stderr.read() if proc.stderr else b""
            time.sleep(rng.uniform(0.005, 0.15))
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=10)
        assert proc.returncode == -signal.SIGKILL
        res = load_snapshot(path)
        assert res.warning is None, res.warning
        assert res.snapshot is not None
        k = _decode_k(res.snapshot)
        assert res.snapshot == _snapshot_for(k)  # exactly a snapshot that was written
        assert k >= start_k  # and not older than the last completed one
        DtcManager(snapshot=res.snapshot)  # the core accepts it
        seen.append(k - start_k)
        start_k = k + 1
    assert max(seen) > 0  # the writer did get through several writes before a kill
