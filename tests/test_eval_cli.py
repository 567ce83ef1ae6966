"""`shockbench eval` argument errors: one line, exit 2; --list prints the grid."""

from __future__ import annotations

from pathlib import Path

import pytest

from tools.cli import main


@pytest.mark.parametrize("argv, text", [
    (["--jobs", "0"], "--jobs must be >= 1"),
    (["--only", "quick-999"], "unknown run id quick-999"),
    (["--runs", "-1"], "--runs must be >= 0"),
])
def test_bad_arguments_exit_2(argv: list[str], text: str,
                              capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["eval", "--suite", "quick", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert text in err and "\n" not in err


def test_from_runs_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["eval", "--from-runs", str(tmp_path / "none.jsonl"),
                 "--out", str(tmp_path)]) == 2
    assert "no such file" in capsys.readouterr().err
    bad = tmp_path / "bad.jsonl"
    bad.write_text("{\"run_id\": \"quick-000\"}\nnot json\n")
    assert main(["eval", "--from-runs", str(bad), "--out", str(tmp_path)]) == 2
    assert "bad.jsonl:2: not a saved run" in capsys.readouterr().err
    binary = tmp_path / "binary.jsonl"
    binary.write_bytes(b"garbage\x00\xff\n")  # not even text: one line, no traceback
    assert main(["eval", "--from-runs", str(binary), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "binary.jsonl: not a saved-runs file" in err and "\n" not in err


def test_list_prints_every_run_with_its_command(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["eval", "--suite", "quick", "--list"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 14
    assert all("shockbench simulate --road" in line and "shockbench replay" in line
               for line in lines)
    assert not any("approximate" in line for line in lines)  # every field has an option
    assert any(line.startswith("quick-1003") and "--pothole" in line for line in lines)
