"""Log replay through the live ECU's frame processing (see docs/replay.md).

- `read_log(path, stats)`: frames of any python-can log format, malformed lines counted.
- `replay_file(path) -> ReplayResult`: the ECU over a log as fast as it can.
- `Replayer`: the same, one frame at a time (`feed`, `finish`).
- `play_realtime(path, bus)`: the log on a bus at its recorded timing (can.MessageSync).
"""

from __future__ import annotations

from tools.replay.engine import Replayer, ReplayResult, build_core, dtc_name, replay_file
from tools.replay.logread import LogReadError, ReadStats, read_log
from tools.replay.realtime import PlayStats, play_realtime

__all__ = [
    "LogReadError", "PlayStats", "ReadStats", "ReplayResult", "Replayer", "build_core",
    "dtc_name", "play_realtime", "read_log", "replay_file",
]
