"""Robust log reading (tools.replay.logread) against independent expectations: a strict
candump parser written here from the can-utils format, python-can's other formats of the
same frames, and can-utils' own log2asc when it is installed."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import can
import pytest

from tools.replay.logread import LogReadError, ReadStats, read_log

FIXTURES = Path(__file__).resolve().parent / "fixtures"

# can-utils lib.c: "(sec.usec) ifname ID#data", ID 3 (SFF) or 8 (EFF) hex digits, data an
# even number of hex digits, "##F" for CAN FD (F = flags nibble), "R" for a remote frame.
CANDUMP = re.compile(
    r"^\((?P<ts>\d+\.\d+)\)(?: (?P<ifname>\S+))? (?P<id>[0-9A-Fa-f]{3}|[0-9A-Fa-f]{8})"
    r"(?:#(?P<rtr>R\d?)|##(?P<fdflags>[0-9A-Fa-f])(?P<fddata>(?:[0-9A-Fa-f]{2})*)"
    r"|#(?P<data>(?:[0-9A-Fa-f]{2})*))(?: [RT])?$"
)


def strict_candump(path: Path) -> tuple[list[tuple[float, int, bool, bool, bytes]], list[int]]:
    """(timestamp, id, is_error, is_remote, data) of each frame line, and the bad lines."""
    frames, bad = [], []
    for lineno, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip():
            continue
        m = CANDUMP.match(line.strip())
        if m is None:
            bad.append(lineno)
            continue
        raw = int(m["id"], 16)
        data = bytes.fromhex(m["fddata"] or m["data"] or "")
        frames.append((float(m["ts"]), raw & 0x1FFFFFFF, bool(raw & 0x20000000),
                       m["rtr"] is not None, data))
    return frames, bad


def read_all(path: Path) -> tuple[list[can.Message], ReadStats]:
    stats = ReadStats(str(path))
    return list(read_log(path, stats)), stats


def test_mixed_candump_matches_strict_parser() -> None:
    path = FIXTURES / "mixed.log"
    frames, stats = read_all(path)
    expected, bad = strict_candump(path)
    assert bad, "the fixture must contain malformed lines"
    assert stats.malformed_lines == len(bad)
    assert stats.bad_lines == bad
    assert stats.first_bad is not None and stats.first_bad.startswith(f"line {bad[0]}:")
    assert [(m.arbitration_id, m.is_error_frame) for m in frames] == \
        [(e[1], e[2]) for e in expected]
    assert [bytes(m.data) for m in frames if not m.is_error_frame and not m.is_remote_frame] \
        == [e[4] for e in expected if not e[2] and not e[3]]
    assert [m.is_remote_frame for m in frames] == [e[3] for e in expected]
    assert [m.timestamp for m in frames] == pytest.approx([e[0] for e in expected], abs=1e-6)
    assert stats.error_frames == sum(e[2] for e in expected) == 2
    assert stats.fd_frames == 1 and stats.remote_frames == 1
    # one frame is stamped earlier than its predecessor
    ts = [e[0] for e in expected]
    assert stats.timestamps_backwards == sum(b < a for a, b in zip(ts, ts[1:], strict=False)) == 1


def test_candump_without_interface_names_reads_the_same_frames() -> None:
    with_names = FIXTURES / "short.log"
    text = with_names.read_text().splitlines()
    frames, _ = read_all(with_names)
    # every other line of mixed.log has no interface name; both come from the same frames
    mixed, _ = read_all(FIXTURES / "mixed.log")
    assert [bytes(m.data) for m in mixed[:60]] == [bytes(m.data) for m in frames[:60]]
    assert all(" can0 " in line for line in text)
    assert "can0" not in (FIXTURES / "mixed.log").read_text().splitlines()[0]


@pytest.mark.parametrize("suffix", [".asc", ".blf", ".trc"])
def test_other_formats_give_the_candump_frames(suffix: str) -> None:
    ref, _ = read_all(FIXTURES / "short.log")
    got, stats = read_all(FIXTURES / f"short{suffix}")
    assert stats.malformed_lines == 0
    assert [(m.arbitration_id, bytes(m.data)) for m in got] == \
        [(m.arbitration_id, bytes(m.data)) for m in ref]
    # relative timing survives (TRC and ASC store offsets from a start time)
    rel = [m.timestamp - got[0].timestamp for m in got]
    rel_ref = [m.timestamp - ref[0].timestamp for m in ref]
    assert rel == pytest.approx(rel_ref, abs=2e-3)


def test_candump_agrees_with_can_utils_log2asc(tmp_path: Path) -> None:
    log2asc = shutil.which("log2asc")
    if log2asc is None:
        pytest.skip("can-utils log2asc not installed")
    out = tmp_path / "short.asc"
    subprocess.run([log2asc, "-I", str(FIXTURES / "short.log"), "-O", str(out), "can0"],
                   check=True, timeout=30)
    via_can_utils, _ = read_all(out)
    ours, _ = read_all(FIXTURES / "short.log")
    assert [(m.arbitration_id, bytes(m.data)) for m in via_can_utils] == \
        [(m.arbitration_id, bytes(m.data)) for m in ours]


def test_bad_lines_do_not_lose_good_ones(tmp_path: Path) -> None:
    good = (FIXTURES / "short.log").read_text().splitlines()
    lines = []
    for k, line in enumerate(good):
        lines.append(line)
        if k % 50 == 7:
            lines.append("(12.5) can0 1O0#00")  # letter O, not zero
    path = tmp_path / "holes.log"
    path.write_text("\n".join(lines) + "\n")
    frames, stats = read_all(path)
    assert len(frames) == len(good)
    assert stats.malformed_lines == len(lines) - len(good)


def test_asc_resumes_without_dropping_the_next_line(tmp_path: Path) -> None:
    text = (FIXTURES / "short.asc").read_text().splitlines()
    first = next(i for i, line in enumerate(text) if " Tx " in line or " Rx " in line)
    bad_line = "   0.001000 1  100             Rx   d 8 00 11 ZZ 33 44 55 66 77"
    broken = text[:first + 1] + [bad_line] + text[first + 1:]
    path = tmp_path / "broken.asc"
    path.write_text("\n".join(broken) + "\n")
    frames, stats = read_all(path)
    ref, _ = read_all(FIXTURES / "short.asc")
    assert stats.malformed_lines == 1
    assert [bytes(m.data) for m in frames] == [bytes(m.data) for m in ref]


def test_trc_unparsable_lines_are_counted(tmp_path: Path) -> None:
    text = (FIXTURES / "foreign.trc").read_text().splitlines()
    path = tmp_path / "cut.trc"
    path.write_text("\n".join(text[:20] + ["    99)"] + text[20:]) + "\n")
    frames, stats = read_all(path)
    assert stats.malformed_lines == 1
    assert len(frames) == len(read_all(FIXTURES / "foreign.trc")[0])


def test_unknown_suffix_and_missing_file(tmp_path: Path) -> None:
    text = tmp_path / "frames.txt"
    text.write_text("(1.0) can0 100#00\n")
    with pytest.raises(LogReadError, match="unknown log format '.txt'"):
        list(read_log(text))
    with pytest.raises(LogReadError, match="no such file"):
        list(read_log(tmp_path / "none.log"))
    bad = tmp_path / "bad.blf"
    bad.write_bytes(b"not a blf file at all")
    with pytest.raises(LogReadError, match="not a readable BLF file"):
        list(read_log(bad))


def test_garbage_has_no_frame_and_names_first_line() -> None:
    frames, stats = read_all(FIXTURES / "garbage.log")
    assert frames == []
    assert stats.first_bad == "line 1: 'candump: interface can0 not found'"


def test_gzip_compressed_logs_are_read(tmp_path: Path) -> None:
    import gzip

    packed = tmp_path / "short.log.gz"
    packed.write_bytes(gzip.compress((FIXTURES / "short.log").read_bytes()))
    frames, stats = read_all(packed)
    ref, _ = read_all(FIXTURES / "short.log")
    assert stats.malformed_lines == 0
    assert [bytes(m.data) for m in frames] == [bytes(m.data) for m in ref]
