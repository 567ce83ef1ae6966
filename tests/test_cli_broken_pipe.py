"""A reader that goes away (`shockbench ... | head`) stops the command quietly: no
traceback on stderr, the exit status a shell gives a tool that SIGPIPE stopped (141)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_a_closed_stdout_pipe_gives_no_traceback() -> None:
    proc = subprocess.Popen([sys.executable, "-m", "tools.cli", "calibrate", "--print-vehicle"],
                            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # before the command has written anything (imports take longer)
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 141
    assert "Traceback" not in err and "BrokenPipeError" not in err, err
