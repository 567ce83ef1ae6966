"""A log on a live bus at its recorded timing, as `canplayer` / `can.player` do.

Timing is python-can's `can.MessageSync` (recorded inter-frame times, pauses longer than
`skip_s` shortened to it). Error frames cannot be transmitted and are skipped; with
`skip_ecu_outputs` the recorded ECU frames (DAMPER_STATUS_<C>, DTC_REPORT) are left out so a
live ECU on the same bus is the only one reporting. Recorded diagnostic frames (the UDS ids
of ecu/uds_transport.py) are left out unless `with_diagnostics`: a tester's recorded
ClearDiagnosticInformation would clear a live ECU's memory.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from dataclasses import dataclass
from os import PathLike

import can

from tools.replay.engine import DIAGNOSTIC_IDS, OUTPUT_IDS
from tools.replay.logread import ReadStats, read_log


@dataclass
class PlayStats:
    sent: int = 0
    skipped_error_frames: int = 0
    skipped_ecu_outputs: int = 0
    skipped_diagnostics: int = 0


def _sendable(frames: Iterator[can.Message], skip_ecu_outputs: bool, with_diagnostics: bool,
              out: PlayStats) -> Iterator[can.Message]:
    for msg in frames:
        standard = not msg.is_extended_id
        if msg.is_error_frame:
            out.skipped_error_frames += 1
        elif skip_ecu_outputs and standard and msg.arbitration_id in OUTPUT_IDS:
            out.skipped_ecu_outputs += 1
        elif not with_diagnostics and standard and msg.arbitration_id in DIAGNOSTIC_IDS:
            out.skipped_diagnostics += 1
        else:
            yield msg


def play_realtime(
    path: str | PathLike[str], bus: can.BusABC, stats: ReadStats | None = None,
    skip_ecu_outputs: bool = False, skip_s: float = 60.0,
    stop: threading.Event | None = None, with_diagnostics: bool = False,
) -> PlayStats:
    """Send every frame of the log on `bus` at its recorded timing; returns what was sent."""
    out = PlayStats()
    frames = _sendable(read_log(path, stats), skip_ecu_outputs, with_diagnostics, out)
    for msg in can.MessageSync(frames, timestamps=True, skip=skip_s):
        if stop is not None and stop.is_set():
            break
        bus.send(msg)
        out.sent += 1
    return out
