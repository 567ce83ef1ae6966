"""Log replay through the live ECU's frame processing (see docs/replay.md).

- `read_log(path, stats)`: frames of any python-can log format, malformed lines counted.
- `replay_file(path, engine="auto") -> ReplayResult`: the ECU over a log as fast as it can
  (engine "streaming": every frame through EcuNode and EcuCore; "batch": tools.replay.fast,
  the same result with the numba batch core; "auto": batch unless the log or core needs
  streaming).
- `Replayer`: the same, one frame at a time (`feed`, `finish`).
- `play_realtime(path, bus)`: the log on a bus at its recorded timing (can.MessageSync).
"""

from __future__ import annotations

from tools.replay.engine import (
    ENGINES,
    Replayer,
    ReplayResult,
    build_core,
    dtc_name,
    replay_file,
)
from tools.replay.logread import LogReadError, ReadStats, read_log
from tools.replay.realtime import PlayStats, play_realtime

__all__ = [
    "ENGINES", "LogReadError", "PlayStats", "ReadStats", "ReplayResult", "Replayer", "build_core",
    "dtc_name", "play_realtime", "read_log", "replay_file",
]
