"""tools.signals: SIGTERM / SIGINT become a stop request, and never deadlock doing so."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

# The race that hung `shockbench bus` on SIGTERM: Python ran the handler in the main thread
# while that thread held the Event's lock inside stop.wait(). Holding the lock by hand and
# calling the installed handler reproduces it deterministically; a handler that sets the
# Event itself blocks forever there (the subprocess then times out).
_HANDLER_UNDER_THE_EVENTS_LOCK = """
import signal, sys
sys.path.insert(0, sys.argv[1])
from tools.signals import stop_on_signals
with stop_on_signals() as stop:
    handler = signal.getsignal(signal.SIGTERM)
    with stop._cond:  # what Event.wait holds while it re-acquires after a timeout
        handler(signal.SIGTERM, None)
    print("set" if stop.wait(5.0) else "not set")
print("restored" if signal.getsignal(signal.SIGTERM) is signal.SIG_DFL else "kept")
"""

_REAL_SIGNALS = """
import os, signal, sys, threading
sys.path.insert(0, sys.argv[1])
from tools.signals import stop_on_signals
for sig in (signal.SIGTERM, signal.SIGINT):
    with stop_on_signals() as stop:
        threading.Timer(0.05, os.kill, (os.getpid(), sig)).start()
        print(sig.name, stop.wait(5.0))
"""


def _run(code: str) -> list[str]:
    out = subprocess.run([sys.executable, "-c", code, str(REPO)], capture_output=True,
                         text=True, timeout=20, check=True)
    return out.stdout.split("\n")[:-1]


def test_a_stop_signal_while_the_main_thread_holds_the_events_lock_does_not_deadlock() -> None:
    assert _run(_HANDLER_UNDER_THE_EVENTS_LOCK) == ["set", "restored"]


def test_sigterm_and_sigint_set_the_stop_event() -> None:
    assert _run(_REAL_SIGNALS) == ["SIGTERM True", "SIGINT True"]
