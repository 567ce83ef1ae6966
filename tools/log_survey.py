"""What a foreign CAN log holds under its DBC (`shockbench import-log --list`): each id per
channel with its frame count, rate and DBC message, each message's signals with unit and
scale, to choose the `--signal` mapping from."""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from os import PathLike
from typing import Any

import numpy as np

from tools.log_import import LogImportError
from tools.replay.logread import LogReadError, ReadStats, read_log


@dataclass
class MessageSurvey:
    """One id on one channel of the log: its DBC message (if any), frames and rate."""

    frame_id: int
    extended: bool
    channel: str
    message: Any  # cantools Message, or None for an id the DBC does not have
    frames: int
    rate_hz: float | None  # from the median interval; None with one frame


def survey_log(path: str | PathLike[str], db: Any) -> tuple[list[MessageSurvey], ReadStats]:
    """Every data frame id of the log, per channel, with its frame count and rate, and the
    DBC message it is (for choosing the --signal mapping); most frequent first."""
    by_key = {(m.frame_id, bool(m.is_extended_frame)): m for m in db.messages}
    times: dict[tuple[int, bool, str], list[float]] = defaultdict(list)
    stats = ReadStats(str(path))
    try:
        for msg in read_log(path, stats):
            if not (msg.is_error_frame or msg.is_remote_frame):
                key = (msg.arbitration_id, bool(msg.is_extended_id), str(msg.channel))
                times[key].append(float(msg.timestamp))
    except LogReadError as err:
        raise LogImportError(str(err)) from None
    out = []
    for (frame_id, extended, channel), t in times.items():
        dt = np.diff(np.sort(np.asarray(t)))
        dt = dt[dt > 0]
        out.append(MessageSurvey(frame_id, extended, channel, by_key.get((frame_id, extended)),
                                 len(t), float(1.0 / np.median(dt)) if len(dt) else None))
    out.sort(key=lambda m: (-m.frames, m.frame_id, m.channel))
    return out, stats


def survey_text(surveys: list[MessageSurvey], stats: ReadStats, db: Any) -> str:
    """`import-log --list`: the log's ids with their DBC messages and signals (unit,
    scale), then the DBC messages the log does not have."""
    lines = [f"{stats.path}: {stats.frames_read} frames, {len(surveys)} ids (per channel), "
             f"{stats.malformed_lines} malformed lines"]
    listed: set[str] = set()
    for m in surveys:
        rate = "" if m.rate_hz is None else f" {m.rate_hz:.4g} Hz"
        ident = f"0x{m.frame_id:08X}" if m.extended else f"0x{m.frame_id:03X}"
        name = m.message.name if m.message is not None else "(not in the DBC)"
        lines.append(f"  {ident} {name}: {m.frames} frames{rate} on {m.channel}")
        if m.message is None or m.message.name in listed:
            continue
        listed.add(m.message.name)
        for sig in m.message.signals:
            lines.append(f"      {m.message.name}.{sig.name}  [{sig.unit or 'no unit'}] "
                         f"scale {sig.scale:g}")
    seen = {(m.frame_id, m.extended) for m in surveys}
    missing = [m.name for m in db.messages if (m.frame_id, bool(m.is_extended_frame))
               not in seen]
    if missing:
        lines.append(f"  in the DBC, not in the log: {', '.join(missing)}")
    return "\n".join(lines)
