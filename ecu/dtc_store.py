"""Non-volatile DTC memory on a PC: the core's snapshot (a tuple of ints) as a small JSON file
with a format version and a CRC-32, written atomically so a crash or power loss at any
moment leaves either the old or the new snapshot, never a torn file."""

from __future__ import annotations

import json
import logging
import os
import tempfile
import zlib
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

from ecu.core.dtc import DtcConfig, DtcManager

FORMAT_NAME = "shockbench-dtc-snapshot"
FORMAT_VERSION = 1

log = logging.getLogger(__name__)


class LoadResult(NamedTuple):
    snapshot: tuple[int, ...] | None  # None: start with a fresh memory
    warning: str | None  # why the stored memory was not used, one line


def _crc32(snapshot: Sequence[int]) -> int:
    canonical = json.dumps(list(snapshot), separators=(",", ":"))
    return zlib.crc32(canonical.encode("ascii")) & 0xFFFFFFFF


def _check_ints(snapshot: Sequence[int]) -> tuple[int, ...]:
    out = tuple(snapshot)
    for k, v in enumerate(out):
        if not isinstance(v, int) or isinstance(v, bool):
            raise ValueError(f"DTC snapshot word {k} is {v!r}, not an int")
    return out


def save_snapshot(path: str | os.PathLike[str], snapshot: Sequence[int]) -> None:
    """Write ``snapshot`` atomically: temp file in the same directory, flush, fsync,
    ``os.replace``, fsync of the directory. One writer per file."""
    words = _check_ints(snapshot)
    target = Path(path)
    doc = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "crc32": _crc32(words),
        "snapshot": list(words),
    }
    data = (json.dumps(doc, separators=(",", ":")) + "\n").encode("ascii")
    directory = target.parent if str(target.parent) else Path(".")
    fd, tmp_name = tempfile.mkstemp(dir=directory, prefix=f".{target.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp_name, target)
    except BaseException:
        try:
            os.unlink(tmp_name)
        except FileNotFoundError:
            pass
        raise
    _fsync_dir(directory)


def _fsync_dir(directory: Path) -> None:
    try:
        dfd = os.open(directory, os.O_RDONLY)
    except OSError:  # e.g. Windows: directories cannot be opened; replace is still atomic
        return
    try:
        os.fsync(dfd)
    except OSError:
        pass
    finally:
        os.close(dfd)


def load_snapshot(path: str | os.PathLike[str]) -> LoadResult:
    """Read a snapshot. A missing, unreadable, corrupt or foreign file never raises: it gives
    ``LoadResult(None, warning)`` (also logged) so the ECU starts with a fresh memory.
    Stale temp files of interrupted writes are removed."""
    target = Path(path)
    _remove_stale_temps(target)
    try:
        raw = target.read_bytes()
    except FileNotFoundError:
        return _fresh(f"DTC memory {target} not found: starting with a cleared memory")
    except OSError as err:
        return _fresh(f"DTC memory {target} unreadable ({err.strerror}): starting cleared")
    try:
        doc = json.loads(raw.decode("ascii"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        return _fresh(f"DTC memory {target} is corrupt (not JSON: {err}): starting cleared")
    problem = _validate(doc)
    if problem:
        return _fresh(f"DTC memory {target} rejected ({problem}): starting cleared")
    return LoadResult(tuple(doc["snapshot"]), None)


def _validate(doc: object) -> str | None:
    if not isinstance(doc, dict):
        return "top level is not an object"
    if doc.get("format") != FORMAT_NAME:
        return f"format {doc.get('format')!r} is not {FORMAT_NAME!r}"
    if doc.get("version") != FORMAT_VERSION:
        return f"version {doc.get('version')!r} is not {FORMAT_VERSION}"
    snap = doc.get("snapshot")
    if not isinstance(snap, list):
        return "no snapshot list"
    try:
        words = _check_ints(snap)
    except ValueError as err:
        return str(err)
    crc = doc.get("crc32")
    if not isinstance(crc, int) or crc != _crc32(words):
        return f"CRC-32 mismatch (stored {crc!r}, computed {_crc32(words)})"
    return None


def _fresh(message: str) -> LoadResult:
    log.warning(message)
    return LoadResult(None, message)


def _remove_stale_temps(target: Path) -> None:
    directory = target.parent if str(target.parent) else Path(".")
    try:
        for p in directory.glob(f".{target.name}.*.tmp"):
            try:
                p.unlink()
            except OSError:
                pass
    except OSError:
        pass


def load_manager(
    path: str | os.PathLike[str], config: DtcConfig | None = None
) -> tuple[DtcManager, str | None]:
    """A DtcManager restored from ``path`` (the DTC words of an `EcuCore.dtc_snapshot`; any
    freeze frames are left out), or a fresh one plus the warning when the file is missing,
    corrupt, or holds a snapshot the current DTC table does not accept."""
    from ecu.core.pipeline import split_snapshot

    result = load_snapshot(path)
    if result.snapshot is None:
        return DtcManager(config), result.warning
    try:
        return DtcManager(config, snapshot=split_snapshot(result.snapshot)[0]), None
    except ValueError as err:
        message = f"DTC memory {path} does not fit this DTC table ({err}): starting cleared"
        log.warning(message)
        return DtcManager(config), message
