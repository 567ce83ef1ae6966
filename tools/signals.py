"""SIGTERM / SIGINT as a stop request for the long-running commands."""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Iterator


@contextlib.contextmanager
def stop_on_signals() -> Iterator[threading.Event]:
    """An Event set by SIGTERM or SIGINT while the block runs (handlers restored after).

    The handler only writes a byte to a pipe; a relay thread sets the Event. Python runs
    signal handlers in the main thread between bytecodes, possibly while that thread holds
    the Event's own lock inside `stop.wait()`: a handler that called `stop.set()` there
    deadlocked (a `shockbench bus` stopped with SIGSTOP, then sent SIGCONT and SIGTERM, hung
    in 1 of 6 test runs and 1 of 24 scripted ones). Outside the main thread (signals cannot
    be caught there) the Event is only set by hand.
    """
    stop = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return
    read_fd, write_fd = os.pipe()
    os.set_blocking(write_fd, False)

    def handler(signum: int, frame: object) -> None:
        with contextlib.suppress(OSError):  # a full pipe already holds a pending request
            os.write(write_fd, b"\0")

    def relay() -> None:
        with contextlib.suppress(OSError):
            while os.read(read_fd, 1):  # b"" once the block has ended
                stop.set()

    relay_thread = threading.Thread(target=relay, name="stop-on-signals", daemon=True)
    relay_thread.start()
    previous = {}
    for sig in (signal.SIGTERM, signal.SIGINT):
        previous[sig] = signal.signal(sig, handler)
    try:
        yield stop
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
        os.close(write_fd)
        relay_thread.join(1.0)
        os.close(read_fd)
