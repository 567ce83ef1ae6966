"""Building the C reference headers' test drivers (tests/test_c_*.py)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
CC = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler on this machine")


def build_driver(source: str, tmp_path: Path, name: str, include: Path | None = None) -> Path:
    """Compile `source` (including c/*.h, and headers of `include`, such as a generated
    calibration header) strictly and under UBSan; skip without UBSan."""
    assert CC is not None
    (tmp_path / f"{name}.c").write_text(source)
    extra = ["-I", str(include)] if include is not None else []
    build = subprocess.run(
        [CC, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wno-unused-result",
         "-fsanitize=undefined", "-fno-sanitize-recover=all", "-I", str(REPO / "c"), *extra,
         "-o", str(tmp_path / name), str(tmp_path / f"{name}.c")],
        capture_output=True, text=True)
    if build.returncode != 0 and "sanitize" in build.stderr:
        pytest.skip(f"no UBSan runtime here: {build.stderr.strip()[:200]}")
    assert build.returncode == 0, build.stderr
    return tmp_path / name


def run_driver(binary: Path, stdin: str) -> list[str]:
    """The driver's output lines; fails on a non-zero exit or any stderr (UBSan's report)."""
    run = subprocess.run([str(binary)], input=stdin, capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 0 and not run.stderr, run.stderr[:2000]
    return run.stdout.splitlines()
