"""`shockbench figures` writes the thesis figures as PNG files."""

from __future__ import annotations

from pathlib import Path

from tools.cli import main

EXPECTED = [f"fig4_{n}_" for n in range(1, 9)] + ["fig3_4_", "fig3_6_", "fig3_8_", "fig3_9_"]


def test_figures_are_written(tmp_path: Path, capsys) -> None:
    assert main(["figures", "--out", str(tmp_path), "--speed-kph", "90"]) == 0
    files = sorted(p.name for p in tmp_path.glob("*.png"))
    for prefix in EXPECTED:
        assert any(f.startswith(prefix) for f in files), prefix
    for f in tmp_path.glob("*.png"):
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f.stat().st_size > 10_000
    assert len(capsys.readouterr().out.splitlines()) == len(files)


def test_bad_speed_is_one_line_error(tmp_path: Path, capsys) -> None:
    assert main(["figures", "--out", str(tmp_path), "--speed-kph", "0"]) == 2
    assert "speed" in capsys.readouterr().err
