"""Robust reading of CAN log files through python-can's readers.

The reader is python-can's, chosen by suffix exactly as `can.LogReader` does (`.log` candump,
`.asc`, `.blf`, `.trc`, `.csv`, `.db`, `.mf4` and their `.gz` forms). This module only keeps a
bad line from ending the read, and counts it:

- Text formats are fed through a line source that numbers the lines. python-can's
  `CanutilsLogReader` raises (ValueError / IndexError) on the first malformed line and its
  iterator is then dead; `read_log` counts the line and starts a new iteration on the same
  line source, which resumes after the bad line (so no good line is lost). `ASCReader` also
  raises on some malformed frame lines, and drops the first line of any new iteration
  (its header scan consumes it), so a blank line is injected before resuming it.
  `TRCReader` drops lines it cannot split into columns with a logged warning: those warnings
  are counted as malformed lines too.
- candump: lines written without an interface name (``(t) 123#...``) are read as channel
  ``can0``; error frames are recognised by the CAN_ERR_FLAG bit of the id (python-can's reader
  only recognises them when CAN_ERR_BUSERROR is also set, and otherwise returns a data frame
  with the flag masked off).
- Binary formats (BLF, ...) cannot resume after corrupt data: the read ends there, counted
  as one malformed record.
"""

from __future__ import annotations

import gzip
import io
import logging
from collections.abc import Iterator
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import Any

import can
from can.io.generic import TextIOMessageReader
from can.io.player import MESSAGE_READERS

CAN_ERR_FLAG = 0x20000000
# Exceptions python-can's text readers raise on a line they cannot parse.
LINE_ERRORS = (ValueError, IndexError, KeyError, TypeError, AttributeError)
DEFAULT_CHANNEL = "can0"


class LogReadError(ValueError):
    """The file cannot be read as a CAN log (one line: file and what was wrong)."""


@dataclass
class ReadStats:
    """What reading a log found, beyond the frames themselves."""

    path: str
    frames_read: int = 0  # every frame python-can returned (data, remote, error)
    error_frames: int = 0
    remote_frames: int = 0
    fd_frames: int = 0
    malformed_lines: int = 0  # lines (records) python-can could not parse
    timestamps_backwards: int = 0  # frames stamped earlier than the frame before
    first_bad: str | None = None  # "line 12: 'text'" of the first malformed line
    lines_read: int = 0
    bad_lines: list[int] = field(default_factory=list)  # first few malformed line numbers

    def note_bad(self, where: str, lineno: int | None) -> None:
        self.malformed_lines += 1
        if self.first_bad is None:
            self.first_bad = where
        if lineno is not None and len(self.bad_lines) < 20:
            self.bad_lines.append(lineno)


class _Lines:
    """Numbered text lines of a file, as the iterable a python-can text reader loops over.

    Each reader iteration does ``for line in self.file``; a new iteration resumes where the
    last stopped. `inject` queues lines to hand out before the file's next line.
    """

    def __init__(self, file: io.TextIOBase, candump: bool) -> None:
        self.file = file
        self.lineno = 0
        self.line = ""
        self._candump = candump
        self._gen = self._lines()
        self._injected: list[str] = []

    def _lines(self) -> Iterator[str]:
        candump = self._candump
        for line in self.file:
            self.lineno += 1
            self.line = line
            if candump and line.count(" ") == 1 and line.startswith("("):
                line = line.replace(" ", f" {DEFAULT_CHANNEL} ", 1)  # no interface name
            yield line

    def __iter__(self) -> _Lines:
        return self

    def __next__(self) -> str:
        if self._injected:
            return self._injected.pop()
        return next(self._gen)

    def inject(self, line: str) -> None:
        self._injected.append(line)

    def close(self) -> None:
        self.file.close()

    def where(self) -> str:
        text = self.line.rstrip("\r\n")
        if len(text) > 80:
            text = text[:77] + "..."
        return f"line {self.lineno}: {text!r}"


class _WarningCounter(logging.Handler):
    """Counts python-can reader warnings (TRCReader: 'Failed to parse message')."""

    def __init__(self, lines: _Lines | None, stats: ReadStats) -> None:
        super().__init__(logging.WARNING)
        self.lines = lines
        self.stats = stats

    def emit(self, record: logging.LogRecord) -> None:
        if "parse" in record.getMessage().lower():
            lineno = self.lines.lineno if self.lines is not None else None
            where = self.lines.where() if self.lines is not None else record.getMessage()
            self.stats.note_bad(where, lineno)


def reader_class(path: Path) -> tuple[type[Any], bool]:
    """python-can's reader for `path`'s suffix (as can.LogReader picks it) and gzip flag."""
    suffixes = [s.lower() for s in path.suffixes]
    gz = bool(suffixes) and suffixes[-1] == ".gz"
    suffix = (suffixes[-2] if len(suffixes) >= 2 else "") if gz else path.suffix.lower()
    try:
        return MESSAGE_READERS[suffix], gz
    except KeyError:
        known = ", ".join(sorted(MESSAGE_READERS))
        raise LogReadError(f"{path}: unknown log format {suffix or '(no suffix)'!r} "
                           f"(python-can reads {known}, optionally .gz)") from None


def _fix_error_frame(msg: can.Message, line: str) -> can.Message:
    """candump: an extended id carrying CAN_ERR_FLAG is an error frame (see module doc)."""
    frame = next((part for part in line.split() if "#" in part), "")
    ident, _, data = frame.partition("#")
    try:
        raw_id = int(ident, 16)
        payload = bytes.fromhex(data)
    except ValueError:
        return msg
    if not raw_id & CAN_ERR_FLAG:
        return msg
    # the error class bits stay in the id and the error data in the payload
    return can.Message(timestamp=msg.timestamp, is_error_frame=True, is_extended_id=True,
                       arbitration_id=raw_id & 0x1FFFFFFF, channel=msg.channel, data=payload,
                       is_rx=msg.is_rx)


def read_log(path: str | PathLike[str], stats: ReadStats | None = None) -> Iterator[can.Message]:
    """Every frame of the log at `path`, in file order; malformed lines are counted in `stats`
    and skipped. LogReadError if the file is missing or of an unknown format."""
    path = Path(path)
    stats = stats if stats is not None else ReadStats(str(path))
    if not path.is_file():
        raise LogReadError(f"{path}: no such file")
    cls, gz = reader_class(path)
    if issubclass(cls, TextIOMessageReader):
        yield from _read_text(path, cls, gz, stats)
    else:
        yield from _read_binary(path, cls, gz, stats)


def _count(msg: can.Message, stats: ReadStats, last_ts: float) -> float:
    stats.frames_read += 1
    if msg.is_error_frame:
        stats.error_frames += 1
    elif msg.is_remote_frame:
        stats.remote_frames += 1
    if msg.is_fd:
        stats.fd_frames += 1
    ts = msg.timestamp
    if ts < last_ts:
        stats.timestamps_backwards += 1
        return last_ts
    return ts


def _read_text(path: Path, cls: type[Any], gz: bool, stats: ReadStats) -> Iterator[can.Message]:
    opener: Any = gzip.open if gz else open
    file = opener(path, "rt", encoding="utf-8", errors="replace", newline=None)
    candump = cls is can.CanutilsLogReader
    lines = _Lines(file, candump)
    resume_with_blank = cls is can.ASCReader
    handler = _WarningCounter(lines, stats)
    log = logging.getLogger("can.io")
    log.addHandler(handler)
    last_ts = float("-inf")
    try:
        reader = cls(file=lines)
        while True:
            try:
                for msg in reader:
                    if candump and msg.is_extended_id:  # error frames are extended too
                        msg = _fix_error_frame(msg, lines.line)
                    last_ts = _count(msg, stats, last_ts)
                    yield msg
                break
            except LINE_ERRORS:
                stats.note_bad(lines.where(), lines.lineno)
                if resume_with_blank:
                    lines.inject("")
    finally:
        log.removeHandler(handler)
        stats.lines_read = lines.lineno
        file.close()


def _read_binary(path: Path, cls: type[Any], gz: bool, stats: ReadStats) -> Iterator[can.Message]:
    source: Any = gzip.open(path, "rb") if gz else path
    last_ts = float("-inf")
    handler = _WarningCounter(None, stats)
    log = logging.getLogger("can.io")
    log.addHandler(handler)
    try:
        reader = cls(file=source)
    except Exception as err:  # corrupt header: nothing to read
        log.removeHandler(handler)
        raise LogReadError(f"{path}: not a readable {cls.__name__[:-6]} file "
                           f"({err or type(err).__name__})") from None
    try:
        for msg in reader:
            last_ts = _count(msg, stats, last_ts)
            yield msg
    except Exception as err:  # corrupt object: the rest cannot be located
        stats.note_bad(f"record after frame {stats.frames_read}: "
                       f"{err or type(err).__name__}", None)
    finally:
        log.removeHandler(handler)
        reader.stop()
