"""A CAN log as columns: every frame python-can's reader returns, in numpy arrays.

`read_table(path, stats)` reads through `tools.replay.logread.read_log` (python-can's reader,
malformed lines counted as for the streaming replay) and keeps per frame the timestamp, id,
flags, DLC, data length and the first 8 data bytes. `signal_values` extracts a DBC signal from
those bytes with the bit layout cantools parsed from the DBC (start bit, length, byte order,
sign), and `e2e_crc_ok` checks the AUTOSAR E2E profile 2 CRC with `dbc.e2e`'s CRC-8H2F table,
both vectorised over many frames.
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass
from itertools import islice
from os import PathLike

import can
import numpy as np
from cantools.database.can import Message as DbcMessage
from cantools.database.can import Signal

from dbc import e2e
from tools.replay.logread import ReadStats, read_log

FLAG_EXTENDED = 1
FLAG_ERROR = 2
FLAG_REMOTE = 4
DATA_BYTES = 8  # bytes kept per frame (every frame the ECU receives has 8 or fewer)
CHUNK_FRAMES = 1 << 13  # frames converted at a time (python-can messages alive at once)
CRC_TABLE = np.array(e2e.CRC8H2F_TABLE, dtype=np.uint8)


@dataclass(frozen=True)
class FrameTable:
    """N frames in file order. `data` (N, 8) uint8 holds the first 8 bytes of each frame,
    zero-padded; `length` the real number of data bytes; `kept` the frames whose (standard)
    id was asked for, as python-can returned them."""

    timestamp: np.ndarray  # float64, s, as in the log
    arbitration_id: np.ndarray  # int64
    flags: np.ndarray  # uint8: FLAG_EXTENDED | FLAG_ERROR | FLAG_REMOTE
    dlc: np.ndarray  # int64
    length: np.ndarray  # int64, len(msg.data)
    data: np.ndarray  # (N, 8) uint8
    kept: list[can.Message]

    def __len__(self) -> int:
        return int(self.timestamp.shape[0])


def read_table(path: str | PathLike[str], stats: ReadStats,
               keep_ids: Collection[int] = ()) -> FrameTable:
    """Every frame of the log at `path` as a FrameTable (see `read_log` for errors and the
    counts in `stats`). Frames with a standard id in `keep_ids` are also kept whole."""
    parts: list[tuple[np.ndarray, ...]] = []
    kept: list[can.Message] = []
    keep = frozenset(keep_ids)
    frames = read_log(path, stats)
    while chunk := list(islice(frames, CHUNK_FRAMES)):
        parts.append(_columns(chunk))
        if keep:
            kept += [m for m in chunk
                     if m.arbitration_id in keep and not m.is_extended_id
                     and not m.is_error_frame]
    if not parts:
        parts.append(_columns([]))
    cols = [np.concatenate([p[k] for p in parts]) for k in range(len(parts[0]))]
    return FrameTable(cols[0], cols[1], cols[2], cols[3], cols[4], cols[5], kept)


def _columns(chunk: list[can.Message]) -> tuple[np.ndarray, ...]:
    n = len(chunk)
    ts = np.array([m.timestamp for m in chunk], dtype=np.float64)
    ids = np.array([m.arbitration_id for m in chunk], dtype=np.int64)
    flags = (np.array([m.is_extended_id for m in chunk], dtype=np.uint8)
             | (np.array([m.is_error_frame for m in chunk], dtype=np.uint8) << 1)
             | (np.array([m.is_remote_frame for m in chunk], dtype=np.uint8) << 2))
    dlc = np.array([m.dlc for m in chunk], dtype=np.int64)
    datas = [m.data for m in chunk]
    length = np.fromiter(map(len, datas), dtype=np.int64, count=n)
    if n and bool((length == DATA_BYTES).all()):
        raw = b"".join(datas)
    else:
        raw = b"".join(bytes(d[:DATA_BYTES]).ljust(DATA_BYTES, b"\0") for d in datas)
    data = np.frombuffer(raw, dtype=np.uint8).reshape(n, DATA_BYTES)
    return ts, ids, flags, dlc, length, data


def words(data: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(little-endian, big-endian) uint64 of each (k, 8) row of data bytes."""
    rows = np.ascontiguousarray(data, dtype=np.uint8)
    return rows.view("<u8").ravel(), rows.view(">u8").ravel()


def signal_values(message: DbcMessage, name: str, le: np.ndarray, be: np.ndarray) -> np.ndarray:
    """Raw int64 values of signal `name` of `message` (as cantools' ``decode(...,
    scaling=False)``) from the frames' `words`: the DBC's start bit, length, byte order and
    signedness, no float and no multiplexing."""
    sig: Signal = message.get_signal_by_name(name)
    if sig.is_float or sig.length > 63 or sig.is_multiplexer or sig.multiplexer_ids:
        raise ValueError(f"{message.name}.{name}: only plain integer signals of <= 63 bits")
    mask = np.uint64((1 << sig.length) - 1)
    if sig.byte_order == "little_endian":
        shift = sig.start
        word = le
    else:  # cantools' Motorola start bit is the MSB, numbered 8 * byte + bit (bit 7 = MSB)
        msb = (sig.start // 8) * 8 + (7 - sig.start % 8)  # 0 = MSB of byte 0
        shift = 64 - (msb + sig.length)
        word = be
    if shift < 0:
        raise ValueError(f"{message.name}.{name}: signal beyond 8 bytes")
    value = ((word >> np.uint64(shift)) & mask).astype(np.int64)
    if sig.is_signed:
        value = np.where(value >= (1 << (sig.length - 1)), value - (1 << sig.length), value)
    return value


def e2e_crc_ok(message_name: str, length: int, data: np.ndarray) -> np.ndarray:
    """Per (k, 8) row: byte 0 is the E2E profile 2 CRC of bytes 1..length-1 and the data ID
    of the row's own alive counter (as `dbc.e2e.crc_ok`)."""
    ids = np.array(e2e.data_ids(message_name), dtype=np.uint8)
    crc = np.full(data.shape[0], 0xFF, dtype=np.uint8)
    for k in range(1, length):
        crc = CRC_TABLE[crc ^ data[:, k]]
    crc = CRC_TABLE[crc ^ ids[data[:, 1] & 0x0F]] ^ np.uint8(0xFF)
    return np.asarray(crc == data[:, 0])
