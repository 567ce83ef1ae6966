"""c/examples/candump_ecu.c, the firmware's host main loop without Python: built the way its
comment says (generated calibration header and frame code, -std=c99, strict, UBSan), run on
candump logs, it must send the frames `shockbench replay` sends, byte for byte and stamped
with the same log times, and step the same ticks."""

from __future__ import annotations

import subprocess
from pathlib import Path

import can
import pytest

from dbc import codec
from dbc.c_source import write_c_sources
from ecu.calibration_c import calibration_to_c_header
from ecu.calibration_io import load_calibration
from plant.frames import write_log
from plant.scenario import Scenario
from plant.sim import run
from tests.c_build import REPO, build_driver, needs_cc
from tools.replay import read_log, replay_file

pytestmark = needs_cc
WORN = Scenario(road_class="C", speed_profile="ramp:30:90:20", duration_s=90.0, sensor="mems",
                health=(0.6, 1.0, 1.0, 0.7), seed=3)


@pytest.fixture(scope="module")
def example(tmp_path_factory: pytest.TempPathFactory) -> Path:
    gen = tmp_path_factory.mktemp("gen")
    (gen / "shockbench_calibration.h").write_text(calibration_to_c_header(load_calibration()))
    write_c_sources(gen)
    source = (REPO / "c" / "examples" / "candump_ecu.c").read_text()
    return build_driver(source, tmp_path_factory.mktemp("bin"), "candump_ecu", include=gen)


@pytest.fixture(scope="module")
def worn_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("logs") / "worn.log"
    write_log(run(WORN), path)
    return path


def run_example(binary: Path, log: Path, tmp_path: Path) -> tuple[list[can.Message], str]:
    done = subprocess.run([str(binary), str(log)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[:2000]
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("candump_ecu: "), done.stderr[:2000]
    out = tmp_path / "ecu.log"
    out.write_text(done.stdout)
    return list(read_log(out)), lines[0]


def frames_of(messages: list[can.Message]) -> list[tuple[int, bytes, float]]:
    return [(m.arbitration_id, bytes(m.data), m.timestamp) for m in messages]


def test_the_worn_drive_gives_the_replays_frames(example: Path, worn_log: Path,
                                                 tmp_path: Path) -> None:
    got, summary = run_example(example, worn_log, tmp_path)
    want = replay_file(worn_log, keep_outputs=True)
    assert frames_of(got) == frames_of(want.outputs)
    assert f"; {want.node['ticks']} ticks, {len(want.outputs)} frames sent;" in summary
    confirmed = {m.arbitration_id for m in got if m.arbitration_id == codec.message(
        "DTC_REPORT").frame_id and codec.decode(m).signals["DTC_STATUS"] & 0x08}
    assert confirmed  # the worn corners' DTCs reach confirmed in the C's own frames


def faulty_log(worn_log: Path, path: Path) -> Path:
    """The first 6 s of the worn drive with lost, corrupted, remote, error and foreign
    frames, a 0.5 s pause (the receive timeout), a timestamp going back, and lines that are
    not candump."""
    frames = []
    for m in can.LogReader(worn_log):
        if m.timestamp > 6.0:
            break
        frames.append(m)
    accel = [i for i, m in enumerate(frames) if 0x100 <= m.arbitration_id <= 0x103]
    frames[accel[400]].data[0] ^= 0x5A  # CRC
    del frames[accel[900]]  # lost
    for m in frames[accel[1500]:]:
        m.timestamp += 0.5  # a pause
    frames.insert(accel[2000], can.Message(timestamp=frames[accel[2000]].timestamp,
                                           arbitration_id=0x101, is_remote_frame=True,
                                           is_extended_id=False))
    frames.insert(accel[2100], can.Message(timestamp=frames[accel[2100]].timestamp,
                                           arbitration_id=0x18FF1234, is_extended_id=True,
                                           data=b"\x01\x02"))
    frames.insert(accel[2200], can.Message(timestamp=frames[accel[2200]].timestamp,
                                           arbitration_id=0x2A0, data=b"\x00" * 8,
                                           is_extended_id=False))
    frames.insert(accel[2300], can.Message(timestamp=frames[accel[2300]].timestamp - 0.3,
                                           arbitration_id=0x7A2, data=b"\x02\x3e\x00",
                                           is_extended_id=False))
    frames.insert(accel[2400], can.Message(timestamp=frames[accel[2400]].timestamp,
                                           is_error_frame=True, arbitration_id=0x20000004,
                                           is_extended_id=True, data=b"\x00" * 8))
    with can.Logger(path) as log:
        for f in frames:
            log.on_message_received(f)
    text = path.read_text().splitlines()
    text.insert(3000, "this is not a frame")
    text.insert(4000, "(12.5) can0 10G#00")  # not a hex id
    path.write_text("\n".join(text) + "\n")
    return path


def test_a_faulty_log_gives_the_replays_frames(example: Path, worn_log: Path,
                                               tmp_path: Path) -> None:
    log = faulty_log(worn_log, tmp_path / "faulty.log")
    got, summary = run_example(example, log, tmp_path)
    want = replay_file(log, keep_outputs=True, engine="streaming")
    assert want.stats.malformed_lines == 2 and "2 malformed lines" in summary
    assert frames_of(got) == frames_of(want.outputs)
    assert f"; {want.node['ticks']} ticks," in summary
    assert "1 not data" in summary and "1 CRC" in summary
