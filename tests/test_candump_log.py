"""The plant's candump log, read by can-utils' log2asc, python-can's LogReader and
`cantools decode` with the project's DBC: every frame, decoded."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import can
import pytest

from dbc import DBC_PATH, codec
from plant import sim
from plant.frames import iter_frames, write_log
from plant.scenario import Scenario

ASC_FRAME = re.compile(
    r"^\s*(\d+\.\d+)\s+1\s+([0-9A-F]+)\s+(Rx|Tx)\s+d\s+(\d)\s+((?:[0-9A-F]{2}\s*)+)$")


@pytest.fixture(scope="module")
def plant_log(tmp_path_factory) -> tuple[Path, list[can.Message]]:
    result = sim.run(Scenario(road_class="C", speed_kph=80.0, duration_s=2.0, seed=3,
                              health={"fl": 0.7}))
    path = tmp_path_factory.mktemp("log") / "plant.log"
    count = write_log(result, path)
    frames = list(iter_frames(result))
    # 2 s: 4 ACCEL at 200/s, VEHICLE_SPEED and RIDE_HEIGHT at 50/s, OPERATION_CYCLE at 10/s
    assert count == len(frames) == 2 * 200 * 4 + 2 * 50 + 2 * 50 + 2 * 10
    return path, frames


def test_python_can_logreader_reads_every_frame(plant_log) -> None:
    path, frames = plant_log
    got = list(can.LogReader(path))
    assert [(m.arbitration_id, bytes(m.data)) for m in got] == [
        (m.arbitration_id, bytes(m.data)) for m in frames]
    assert [m.timestamp for m in got] == pytest.approx([m.timestamp for m in frames], abs=1e-6)
    for m in got:
        codec.decode(m)  # E2E CRC checked
    # timestamps are sample times: tick k at k * 5 ms
    accel = [m for m in got if m.arbitration_id == 0x100]
    assert [round(m.timestamp * 200) for m in accel] == list(range(400))


def test_cantools_decode_cli_decodes_every_frame(plant_log) -> None:
    path, frames = plant_log
    with path.open() as stdin:
        out = subprocess.run([sys.executable, "-m", "cantools", "decode", "--single-line",
                              str(DBC_PATH)], stdin=stdin, capture_output=True, text=True,
                             timeout=60, check=True).stdout
    lines = out.splitlines()
    assert len(lines) == len(frames)
    names = [codec.message_by_id(m.arbitration_id).name for m in frames]
    for line, name in zip(lines, names, strict=True):
        assert f":: {name}(" in line, line
    assert "Unknown" not in out


@pytest.mark.skipif(shutil.which("log2asc") is None,
                    reason="can-utils' log2asc not installed (apt-get install -y can-utils)")
def test_can_utils_log2asc_converts_every_frame(plant_log, tmp_path) -> None:
    path, frames = plant_log
    asc = tmp_path / "plant.asc"
    subprocess.run(["log2asc", "-I", str(path), "-O", str(asc), "can0"], check=True, timeout=60)
    rows = [ASC_FRAME.match(line) for line in asc.read_text().splitlines()]
    rows = [r for r in rows if r]
    assert len(rows) == len(frames)
    for row, msg in zip(rows, frames, strict=True):
        assert int(row.group(2), 16) == msg.arbitration_id
        assert row.group(3) == "Tx"
        assert int(row.group(4)) == msg.dlc
        assert bytes.fromhex(row.group(5)) == bytes(msg.data)
    # and python-can reads can-utils' ASC back
    back = list(can.ASCReader(asc))
    assert [bytes(m.data) for m in back] == [bytes(m.data) for m in frames]
