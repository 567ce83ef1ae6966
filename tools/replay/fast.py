"""The batch replay: the streaming engine's result, with the core stepped by `ecu.batch`.

`replay_batch` reads the log into columns (`tools.replay.table`) and works out, without the
core, every tick the live node (`ecu.node.EcuNode`) would step, with its samples, speed,
the frame whose arrival steps it, operation-cycle starts and ignition-off reports. Then
`ecu.batch.BatchEcu` (bit-identical per tick to `EcuCore`) steps all ticks at once, and the
output frames are sent from its per-tick arrays through the node's own encoders (`ecu.io`)
into the streaming engine's output bookkeeping (`OutputLog`). Two routes to the ticks:

- tick-indexed (`plan_regular`): when the four corners of each tick arrive together,
  E2E-valid, tick after tick, everything is vectorised (lengths, E2E CRC, alive counters,
  SAMPLE_TICK groups, receive timeouts); RIDE_HEIGHT, VEHICLE_SPEED and OPERATION_CYCLE
  frames (11 % of the frames) go through the node's own decoders, E2E receivers and cycle
  logic one by one.
- aligned (`plan_aligned`), for any other log: every received frame in file order through
  the node's own E2E receivers, `TickAligner` (gaps, late and duplicate samples, resyncs,
  receive timeouts) and cycle logic, with the ACCEL signals decoded vectorised; only the
  core steps are deferred, so missing and E2E-bad samples reach the batch core as
  sample_ok False exactly as they reach EcuCore.

`Irregular` (a core the batch form cannot run, non-finite timestamps) sends the caller to
the streaming engine, which handles everything (docs/replay.md).
"""

from __future__ import annotations

import gc
from dataclasses import dataclass, field
from os import PathLike
from typing import Any

import can
import numpy as np

from dbc import CORNERS, accel_message_name, codec
from dbc.e2e import E2EStatus
from ecu import io
from ecu.node import (
    DTC_EVERY_TICKS,
    RIDE_STALE_TICKS,
    SPEED_STALE_TICKS,
    STATUS_EVERY_TICKS,
    TICK_MODULO,
    AlignedTick,
    TickAligner,
)
from tools.replay.engine import (
    DIAGNOSTIC_IDS,
    KNOWN_IDS,
    OUTPUT_IDS,
    OutputLog,
    ReplayResult,
    _idle_flush_s,
    _rx_ids,
    distance_km,
    node_counts,
)
from tools.replay.logread import ReadStats
from tools.replay.table import (
    CHUNK_FRAMES,
    FLAG_ERROR,
    FLAG_EXTENDED,
    FLAG_REMOTE,
    FrameTable,
    e2e_crc_ok,
    read_table,
    signal_values,
    words,
)

N_CORNERS = len(CORNERS)
BLOCK_TICKS = 1 << 15  # ticks per BatchEcu.run call (memory of its per-tick outputs)
NO_TICK = -(1 << 62)  # speed_tick of a VEHICLE_SPEED frame that came before any ACCEL frame
ACCEL_MESSAGES = [codec.message(accel_message_name(c)) for c in CORNERS]


class Irregular(Exception):
    """The log or the core needs the streaming engine; str() says why."""


class NotTickIndexed(Exception):
    """The log needs the node's aligner (`plan_aligned`); str() says why."""


@dataclass
class Plan:
    """What the node would do with the log, tick-indexed (G ticks stepped)."""

    tick: np.ndarray  # (G,) unwrapped SAMPLE_TICK of each stepped tick
    body: np.ndarray  # (G, 4) int64 counts (0 where the sample is missing)
    wheel: np.ndarray  # (G, 4)
    ok: np.ndarray | None  # (G, 4) bool sample_ok, None = all True
    step_frame: np.ndarray  # (G,) index of the frame being processed when the tick steps
    speed: np.ndarray  # (G,) speed_q9_7 the core is given (-1 unknown)
    # (G, 4) ride_height_s12 / ride_fresh the core is given (EcuNode._step); None = no
    # RIDE_HEIGHT frame was accepted (all 0 / False)
    ride: np.ndarray | None = None
    ride_fresh: np.ndarray | None = None
    cycle_starts: list[int] = field(default_factory=list)  # ticks stepped before each start
    reports: list[tuple[int, int]] = field(default_factory=list)  # ignition off: (ticks, frame)
    errors: dict[str, int] = field(default_factory=dict)  # node error kinds, in node order
    frames_in: int = 0  # frames the node received
    late_frames: int = 0
    duplicate_frames: int = 0
    resyncs: int = 0
    unknown_frames: int = 0
    diagnostic_frames: int = 0
    frames_other: int = 0
    irregular: str | None = None  # why the tick-indexed route did not apply


@dataclass(frozen=True)
class _Frames:
    """The table sorted into the replay's categories (Replayer.feed)."""

    rx: np.ndarray  # received by the node (bool, N)
    accel: np.ndarray  # received ACCEL frames
    foreign: np.ndarray  # ids the DBC does not know, nor the UDS ids
    diagnostic: np.ndarray  # UDS on ISO-TP at the default ids
    other: np.ndarray  # DBC frames the ECU does not receive


def _categories(table: FrameTable) -> _Frames:
    ts, ids, flags = table.timestamp, table.arbitration_id, table.flags
    if not np.isfinite(ts).all():
        raise Irregular(f"frame {int(np.flatnonzero(~np.isfinite(ts))[0])}: timestamp "
                        "not a finite number")
    err = (flags & FLAG_ERROR) != 0
    ext = (flags & FLAG_EXTENDED) != 0
    rx = ~err & ~ext & np.isin(ids, np.array(sorted(_rx_ids()), dtype=np.int64))
    known = np.array(sorted(2 * i + int(e) for i, e in KNOWN_IDS), dtype=np.int64)
    unknown = ~err & ~rx & ~np.isin(2 * ids + ext, known)
    remote = (flags & FLAG_REMOTE) != 0
    diagnostic = unknown & ~ext & ~remote & np.isin(
        ids, np.array(sorted(DIAGNOSTIC_IDS), dtype=np.int64))
    foreign = unknown & ~diagnostic
    accel_ids = np.array([m.frame_id for m in ACCEL_MESSAGES], dtype=np.int64)
    return _Frames(rx, rx & np.isin(ids, accel_ids), foreign, diagnostic,
                   ~err & ~rx & ~unknown)


def plan(table: FrameTable) -> Plan:
    """The node's behaviour on `table`: tick-indexed if it can be, else aligned."""
    cat = _categories(table)
    try:
        p = plan_regular(table, cat)
    except NotTickIndexed as why:
        p = plan_aligned(table, cat)
        p.irregular = str(why)
    p.frames_in = int(cat.rx.sum())
    p.unknown_frames = int(cat.foreign.sum())
    p.diagnostic_frames = int(cat.diagnostic.sum())
    p.frames_other = int(cat.other.sum())
    return p


def plan_regular(table: FrameTable, cat: _Frames) -> Plan:
    """Tick-indexed plan; NotTickIndexed (naming the first frame) if the log is not."""
    if (cat.rx & ((table.flags & FLAG_REMOTE) != 0)).any():
        k = int(np.flatnonzero(cat.rx & ((table.flags & FLAG_REMOTE) != 0))[0])
        raise NotTickIndexed(f"frame {k}: remote frame of a received id")
    p = _plan_accel(table, np.flatnonzero(cat.accel))
    accel_before = np.cumsum(cat.accel) - cat.accel  # ACCEL frames before each frame
    _check_idle_flushes(table.timestamp, np.flatnonzero(cat.rx), accel_before)
    _plan_slow_streams(table, np.flatnonzero(cat.rx & ~cat.accel), accel_before, p)
    return p


def _plan_accel(table: FrameTable, idx: np.ndarray) -> Plan:
    """Tick-indexed samples from the ACCEL frames at file indices `idx`."""
    m = idx.shape[0]
    data = table.data[idx]
    length_ok = (table.dlc[idx] == 8) & (table.length[idx] == 8)
    if not length_ok.all():
        k = int(idx[np.flatnonzero(~length_ok)[0]])
        raise NotTickIndexed(f"frame {k}: ACCEL frame length")
    corner, tick_raw, body, wheel = accel_signals(table, idx)
    for c, msg in enumerate(ACCEL_MESSAGES):
        rows = np.flatnonzero(corner == c)
        ok = e2e_crc_ok(msg.name, msg.length, data[rows])
        if not ok.all():
            k = int(idx[rows[np.flatnonzero(~ok)[0]]])
            raise NotTickIndexed(f"frame {k}: {msg.name} E2E CRC error")
        step = (np.diff((data[rows, 1] & 0x0F).astype(np.int64))) % 16
        seq_ok = (step >= 1) & (step <= io.MAX_DELTA_COUNTER)
        if not seq_ok.all():
            k = int(idx[rows[np.flatnonzero(~seq_ok)[0] + 1]])
            raise NotTickIndexed(f"frame {k}: {msg.name} E2E counter repeated or out of "
                                 "sequence")
    g = m // N_CORNERS
    raw = tick_raw[:N_CORNERS * g].reshape(g, N_CORNERS)
    first = int(raw[0, 0]) if g else 0
    expect = (first + np.arange(g, dtype=np.int64)) % TICK_MODULO
    same = (raw == expect[:, None]).all(axis=1)
    complete = (np.left_shift(1, corner[:N_CORNERS * g].reshape(g, N_CORNERS)).sum(axis=1)
                == (1 << N_CORNERS) - 1)
    regular = same & complete
    if not regular.all():
        k = int(np.flatnonzero(~regular)[0])
        raise NotTickIndexed(f"frames {int(idx[4 * k])}..{int(idx[4 * k + 3])}: not the "
                             f"four corners of SAMPLE_TICK {int(expect[k])} (missing, "
                             "duplicate, late or reordered samples, or a restart)")
    if m % N_CORNERS:
        raise NotTickIndexed(f"{m} ACCEL frames: the last tick is incomplete")
    rows = np.repeat(np.arange(g), N_CORNERS)
    b = np.zeros((g, N_CORNERS), dtype=np.int64)
    w = np.zeros((g, N_CORNERS), dtype=np.int64)
    b[rows, corner] = body
    w[rows, corner] = wheel
    return Plan(tick=first + np.arange(g, dtype=np.int64), body=b, wheel=w, ok=None,
                step_frame=idx[N_CORNERS - 1::N_CORNERS], speed=np.full(g, -1, dtype=np.int64))


def accel_signals(table: FrameTable, idx: np.ndarray) -> tuple[np.ndarray, ...]:
    """(corner, SAMPLE_TICK, BODY_ACCEL, WHEEL_ACCEL) of the ACCEL frames at `idx`, by each
    corner's DBC layout (8-byte messages)."""
    m = idx.shape[0]
    corner = np.searchsorted(np.array([mm.frame_id for mm in ACCEL_MESSAGES]),
                             table.arbitration_id[idx])
    le, be = words(table.data[idx])
    tick_raw = np.empty(m, dtype=np.int64)
    body = np.empty(m, dtype=np.int64)
    wheel = np.empty(m, dtype=np.int64)
    for c, msg in enumerate(ACCEL_MESSAGES):
        if msg.length != 8:
            raise Irregular(f"{msg.name}: DBC length {msg.length}, the batch engine needs 8")
        rows = np.flatnonzero(corner == c)
        tick_raw[rows] = signal_values(msg, "SAMPLE_TICK", le[rows], be[rows])
        body[rows] = signal_values(msg, "BODY_ACCEL", le[rows], be[rows])
        wheel[rows] = signal_values(msg, "WHEEL_ACCEL", le[rows], be[rows])
    return corner, tick_raw, body, wheel


def _check_idle_flushes(ts: np.ndarray, rx_idx: np.ndarray, accel_before: np.ndarray) -> None:
    """The node's receive timeout (a gap > IDLE_FLUSH_S before a received frame) must find
    no tick half received."""
    if rx_idx.shape[0] < 2:
        return
    rts = ts[rx_idx]
    gap = rts[1:] - np.maximum.accumulate(rts)[:-1] > _idle_flush_s()
    mid = gap & (accel_before[rx_idx[1:]] % N_CORNERS != 0)
    if mid.any():
        k = int(rx_idx[1:][np.flatnonzero(mid)[0]])
        raise NotTickIndexed(f"frame {k}: receive timeout (> {_idle_flush_s():g} s without "
                             "a frame) in the middle of a tick")


def _plan_slow_streams(table: FrameTable, idx: np.ndarray, accel_before: np.ndarray,
                       p: Plan) -> None:
    """RIDE_HEIGHT, VEHICLE_SPEED and OPERATION_CYCLE frames through the node's own
    decoders, E2E receivers and cycle logic (`EcuNode.on_frame`, `_on_cycle`), in file
    order."""
    receivers = io.Receivers()
    ev_accel: list[int] = []  # ACCEL frames before each accepted speed frame
    ev_speed: list[int] = []
    ev_tick: list[int] = []
    rv_accel: list[int] = []  # ACCEL frames before each accepted RIDE_HEIGHT frame
    rv_values: list[tuple[int, ...]] = []
    rv_valid: list[tuple[bool, ...]] = []
    rv_tick: list[int] = []
    ignition: bool | None = None
    cycle_number: int | None = None
    first = int(p.tick[0]) if p.tick.shape[0] else 0
    for i, arb, a in zip(idx.tolist(), table.arbitration_id[idx].tolist(),
                         accel_before[idx].tolist(), strict=True):
        msg = _message(table, i)
        try:
            if arb == io.SPEED_ID:
                speed = io.decode_speed(msg, receivers)
                ev_accel.append(a)
                ev_speed.append(speed)
                ev_tick.append(first + (a - 1) // N_CORNERS if a else NO_TICK)
            elif arb == io.RIDE_ID:
                ride = io.decode_ride_height_frame(msg, receivers)
                rv_accel.append(a)
                rv_values.append(ride.heights_s12)
                rv_valid.append(io.ride_usable(ride))
                rv_tick.append(first + (a - 1) // N_CORNERS if a else NO_TICK)
            elif arb == io.CYCLE_ID:
                cycle = io.decode_operation_cycle(msg, receivers)
                new_cycle = cycle.ignition and (
                    not ignition or cycle.cycle_number != cycle_number)
                if not cycle.ignition and ignition:
                    if a % N_CORNERS:
                        raise NotTickIndexed(f"frame {i}: ignition off in the middle of a tick")
                    if a:
                        p.reports.append((a // N_CORNERS, i))
                ignition = cycle.ignition
                cycle_number = cycle.cycle_number
                if new_cycle:
                    p.cycle_starts.append(a // N_CORNERS)
        except io.FrameError as err:
            kind = type(err).__name__
            p.errors[kind] = p.errors.get(kind, 0) + 1
    g = p.body.shape[0]
    if rv_accel and g:  # EcuNode._step's ride heights: latest values, fresh once
        at = np.searchsorted(np.array(rv_accel), N_CORNERS * np.arange(g) + N_CORNERS - 1,
                             side="right") - 1
        known = at >= 0
        new = known & (at != np.concatenate(([-1], at[:-1])))
        at = np.maximum(at, 0)
        recent = known & (p.tick - np.array(rv_tick, dtype=np.int64)[at] <= RIDE_STALE_TICKS)
        p.ride = np.where(recent[:, None], np.array(rv_values, dtype=np.int64)[at], 0)
        p.ride_fresh = (recent & new)[:, None] & np.array(rv_valid, dtype=np.bool_)[at]
    if not ev_accel or not g:
        return
    at = np.searchsorted(np.array(ev_accel), N_CORNERS * np.arange(g) + N_CORNERS - 1,
                         side="right") - 1
    known = at >= 0
    at = np.maximum(at, 0)
    tick = p.tick
    fresh = known & (tick - np.array(ev_tick, dtype=np.int64)[at] <= SPEED_STALE_TICKS)
    p.speed = np.where(fresh, np.array(ev_speed, dtype=np.int64)[at], -1)


def plan_aligned(table: FrameTable, cat: _Frames) -> Plan:
    """Any log: `Replayer.feed` / `EcuNode.on_frame` for every received frame in file order,
    with the node's own E2E receivers, TickAligner, decoders and cycle logic; a tick is
    recorded (samples, speed, frame) where the node would step the core."""
    rx_idx = np.flatnonzero(cat.rx)
    accel_idx = np.flatnonzero(cat.accel)
    corner, tick_raw, body, wheel = accel_signals(table, accel_idx)
    if not accel_idx.size:  # no ACCEL frame: placeholders, never used
        corner = tick_raw = body = wheel = np.zeros(1, dtype=np.int64)
    accel_at = np.maximum(np.cumsum(cat.accel) - 1, 0)  # index into the ACCEL arrays
    plain = cat.accel & (table.dlc == 8) & (table.length == 8) & (
        (table.flags & FLAG_REMOTE) == 0)
    receivers = io.Receivers()
    by_id = receivers.by_id
    aligner = TickAligner()
    idle_s = _idle_flush_s()
    errors: dict[str, int] = {}
    ticks: list[AlignedTick] = []
    step_frame: list[int] = []
    speeds: list[int] = []
    rides: list[tuple[int, ...]] = []
    ride_fresh: list[tuple[bool, ...]] = []
    starts: list[int] = []
    reports: list[tuple[int, int]] = []
    speed, speed_tick = -1, None
    no_ride, none_fresh = (0,) * N_CORNERS, (False,) * N_CORNERS
    ride: list[Any] = [no_ride, none_fresh, None, False]  # values, valid, tick, new
    ignition: bool | None = None
    cycle_number: int | None = None
    ok_status = E2EStatus.OK

    def step(released: list[AlignedTick], frame: int) -> None:  # EcuNode._step, core deferred
        for t in released:
            ticks.append(t)
            step_frame.append(frame)
            stale = speed_tick is None or t.tick - speed_tick > SPEED_STALE_TICKS
            speeds.append(-1 if stale else speed)
            if ride[2] is None or t.tick - ride[2] > RIDE_STALE_TICKS:
                rides.append(no_ride)
                ride_fresh.append(none_fresh)
            else:
                rides.append(ride[0])
                ride_fresh.append(ride[1] if ride[3] else none_fresh)
            ride[3] = False

    def fail(err: io.FrameError) -> None:
        kind = type(err).__name__
        errors[kind] = errors.get(kind, 0) + 1

    last_rx: float | None = None
    for start in range(0, rx_idx.shape[0], CHUNK_FRAMES):  # lists per chunk: bounded memory
        idx = rx_idx[start:start + CHUNK_FRAMES]
        j = accel_at[idx]
        rows = zip(idx.tolist(), table.timestamp[idx].tolist(),
                   table.arbitration_id[idx].tolist(), plain[idx].tolist(),
                   corner[j].tolist(), tick_raw[j].tolist(), body[j].tolist(),
                   wheel[j].tolist(), strict=True)
        blob = table.data[idx].tobytes()
        for k, (i, t_s, arb, fast, c, raw, b, w) in enumerate(rows):
            if last_rx is not None and t_s - last_rx > idle_s:
                step(aligner.flush(), i)  # EcuNode.on_idle: the live receive timeout
            last_rx = t_s if last_rx is None or t_s > last_rx else last_rx
            if fast:  # io.decode_accel without cantools: the signals are decoded already
                status = by_id[arb].check(blob[8 * k:8 * k + 8])
                if status is ok_status:
                    step(aligner.add(c, raw, b, w), i)
                else:
                    fail(_e2e_error(status, arb))
                continue
            try:
                msg = _message(table, i)
                if arb in io.ACCEL_IDS:
                    a = io.decode_accel(msg, receivers)  # raises: remote or wrong length
                    step(aligner.add(a.corner, a.sample_tick_raw, a.body_q4_11, a.wheel_q4_11),
                         i)
                elif arb == io.RIDE_ID:  # EcuNode._on_ride_height
                    r = io.decode_ride_height_frame(msg, receivers)
                    ride[:] = [r.heights_s12, io.ride_usable(r), aligner.newest, True]
                elif arb == io.SPEED_ID:
                    speed = io.decode_speed(msg, receivers)
                    speed_tick = aligner.newest
                elif arb == io.CYCLE_ID:  # EcuNode._on_cycle
                    cycle = io.decode_operation_cycle(msg, receivers)
                    new_cycle = cycle.ignition and (
                        not ignition or cycle.cycle_number != cycle_number)
                    if not cycle.ignition and ignition:
                        step(aligner.flush(), i)  # drive ended: finish its ticks and report
                        if ticks:
                            reports.append((len(ticks), i))
                    ignition = cycle.ignition
                    cycle_number = cycle.cycle_number
                    if new_cycle:
                        starts.append(len(ticks))
            except io.FrameError as err:
                fail(err)
    step(aligner.flush(), len(table) - 1)  # EcuNode.finish at the end of the log
    g = len(ticks)
    arr = np.array([(t.tick, *t.body_q4_11, *t.wheel_q4_11, *t.sample_ok) for t in ticks],
                   dtype=np.int64).reshape(g, 1 + 3 * N_CORNERS)
    return Plan(tick=arr[:, 0], body=arr[:, 1:5], wheel=arr[:, 5:9], ok=arr[:, 9:13] != 0,
                step_frame=np.array(step_frame, dtype=np.int64),
                speed=np.array(speeds, dtype=np.int64),
                ride=np.array(rides, dtype=np.int64).reshape(g, N_CORNERS),
                ride_fresh=np.array(ride_fresh, dtype=np.bool_).reshape(g, N_CORNERS),
                cycle_starts=starts, reports=reports,
                errors=errors, late_frames=aligner.late_frames,
                duplicate_frames=aligner.duplicate_frames, resyncs=aligner.resyncs)


def _e2e_error(status: E2EStatus, arb: int) -> io.FrameError:
    """The error `ecu.io` raises for a failed E2E check (the kind is what is counted)."""
    name = codec.message_by_id(arb).name
    if status is E2EStatus.ERROR:
        return io.E2ECrcError(f"{name}: E2E CRC mismatch")
    return io.E2ECounterError(f"{name}: counter {status.value}")


def _message(table: FrameTable, i: int) -> can.Message:
    """Frame `i` as a python-can message for the node's decoders (data beyond 8 bytes is
    zeros: only its length matters to them)."""
    n = int(table.length[i])
    data = table.data[i, :min(n, 8)].tobytes() + bytes(max(0, n - 8))
    return can.Message(arbitration_id=int(table.arbitration_id[i]), is_extended_id=False,
                       is_remote_frame=bool(table.flags[i] & FLAG_REMOTE),
                       dlc=int(table.dlc[i]), data=data)


def make_batch(core: Any, form: str = "numba") -> Any:
    """`ecu.batch.BatchEcu` (form "numba") or the C core `ecu.c_core.CEcu` (form "c") in the
    state of `core`; Irregular if that form cannot run it (not a fresh EcuCore, a calibration
    beyond the kernel's bounds, no C compiler)."""
    try:
        from ecu.batch import BatchEcu
        from ecu.core.pipeline import EcuCore
    except ImportError as err:
        raise Irregular(f"the batch ECU is not available ({err})") from None
    if not isinstance(core, EcuCore):
        raise Irregular(f"the core is a {type(core).__name__}, not a fresh EcuCore")
    if form == "c":
        from ecu.c_core import CCoreError, CEcu

        try:
            return CEcu.from_core(core)
        except (ValueError, CCoreError) as err:
            raise Irregular(str(err)) from None
    try:
        return BatchEcu.from_core(core)
    except ValueError as err:
        raise Irregular(str(err)) from None


def run_and_send(ecu: Any, p: Plan, now: np.ndarray, log: OutputLog) -> int:
    """Step `ecu` (a BatchEcu) over the plan's ticks, a block at a time (bounded memory),
    operation cycles started where the node starts them, and send into `log`, in order, the
    frames `EcuNode._step` / `report` / `finish` would send. Returns the frames sent."""
    from ecu.core.dtc import DTC_CODES
    from ecu.core.pipeline import CornerStatus

    g = p.tick.shape[0]
    starts: dict[int, int] = {}
    for b in p.cycle_starts:
        starts[b] = starts.get(b, 0) + 1
    if g == 0:
        for _ in range(sum(starts.values())):
            ecu.start_operation_cycle()
        return 0
    cum = np.cumsum(np.where(p.speed > 0, p.speed, 0)).tolist()
    step_now = now[p.step_frame].tolist()
    reports = sorted((b - 1, frame) for b, frame in p.reports)  # after tick b - 1
    bounds = sorted({*range(0, g, BLOCK_TICKS), *(b for b in starts if 0 < b < g), g})
    senders = io.Senders()
    total = len(DTC_CODES)
    sent = 0

    def send_status(row: list[list[int]], c_now: float, dist: Any) -> None:
        nonlocal sent
        for c in range(N_CORNERS):
            st = CornerStatus(row[0][c], row[1][c], row[2][c], row[3][c], row[4][c])
            log.emit(io.encode_damper_status(c, st, senders), c_now, dist)
        sent += N_CORNERS

    def send_dtcs(status: list[int], amber: bool, c_now: float, dist: Any,
                  only: list[int] | None) -> None:
        nonlocal sent
        for index in (range(total) if only is None else only):
            log.emit(io.encode_dtc_report(index, DTC_CODES[index], status[index], total, amber,
                                          senders), c_now, dist)
            sent += 1

    prev: np.ndarray | None = None  # DTC status bytes of the tick before the block
    last: tuple[list[list[int]], list[int], bool] | None = None
    r = 0
    for k0, k1 in zip(bounds[:-1], bounds[1:], strict=True):
        for _ in range(starts.get(k0, 0)):
            ecu.start_operation_cycle()
        o = ecu.run(p.body[k0:k1], p.wheel[k0:k1], None if p.ok is None else p.ok[k0:k1],
                    ride_height_s12=None if p.ride is None else p.ride[k0:k1],
                    ride_fresh=None if p.ride_fresh is None else p.ride_fresh[k0:k1])
        fields = (o.state, o.health_q15, o.confidence_halfpct, o.saturation_count,
                  o.vrel_rms_q6_mmps)
        dtc = o.dtc_status
        tick = p.tick[k0:k1]
        status_due = tick % STATUS_EVERY_TICKS == 0
        all_due = tick % DTC_EVERY_TICKS == 0
        before = np.concatenate([dtc[:1] if prev is None else prev[None], dtc[:-1]])
        differ = dtc != before
        changed = differ.any(axis=1)
        if prev is None:
            all_due[0] = True  # the node's first step reports every DTC
        due = np.flatnonzero(status_due | all_due | changed).tolist()
        while r < len(reports) and reports[r][0] < k1:  # ignition off in this block
            due.append(reports[r][0] - k0)
            r += 1
        for i in sorted(set(due)):
            row = [f[i].tolist() for f in fields]
            status = dtc[i].tolist()
            amber = bool(o.amber_lamp[i])
            dist = _distance(cum[k0 + i])
            t_now = step_now[k0 + i]
            if status_due[i]:
                send_status(row, t_now, dist)
            if all_due[i]:
                send_dtcs(status, amber, t_now, dist, None)
            elif changed[i]:
                send_dtcs(status, amber, t_now, dist, np.flatnonzero(differ[i]).tolist())
            for tick_at, frame in reports:  # EcuNode.report() on the ignition-off edge
                if tick_at == k0 + i:
                    send_status(row, float(now[frame]), dist)
                    send_dtcs(status, amber, float(now[frame]), dist, None)
        prev = dtc[-1].copy()
        last = ([f[-1].tolist() for f in fields], dtc[-1].tolist(), bool(o.amber_lamp[-1]))
    for _ in range(starts.get(g, 0)):
        ecu.start_operation_cycle()
    assert last is not None
    # EcuNode.finish(): a last report at the end of the log
    dist = _distance(cum[-1])
    send_status(last[0], float(now[-1]), dist)
    send_dtcs(last[1], last[2], float(now[-1]), dist, None)
    return sent


def _distance(speed_sum_q9_7: int) -> Any:
    return lambda: distance_km(speed_sum_q9_7)


def replay_batch(path: str | PathLike[str], core: Any, keep_outputs: bool = False,
                 keep_recorded: bool = False, form: str = "numba") -> ReplayResult:
    """The streaming engine's `ReplayResult` for the log at `path`, by the batch ECU (or,
    form "c", the C core); Irregular (before or after reading) if the log or the core needs
    the streaming engine."""
    ecu = make_batch(core, form)
    stats = ReadStats(str(path))
    gc_was_on = gc.isenabled()
    gc.disable()  # millions of short-lived messages and tuples, no cycles: 20 % faster
    try:
        table = read_table(path, stats, keep_ids=OUTPUT_IDS if keep_recorded else ())
        p = plan(table)
    finally:
        if gc_was_on:
            gc.enable()
    r = ReplayResult(stats, engine="c" if form == "c" else "batch", engine_reason=p.irregular)
    r.unknown_frames = p.unknown_frames
    r.diagnostic_frames = p.diagnostic_frames
    r.frames_other = p.frames_other
    if keep_recorded:
        r.recorded_outputs = table.kept
    now = np.maximum.accumulate(table.timestamp)
    if len(table):
        r.log_start = float(table.timestamp[0])
        r.log_duration_s = float(now[-1]) - r.log_start
    log = OutputLog(r, keep_outputs)
    try:
        sent = run_and_send(ecu, p, now, log)
    except ValueError as err:  # a BatchEcu limit (the streaming core has none)
        raise Irregular(f"batch ECU: {err}") from None
    speed_sum = int(np.where(p.speed > 0, p.speed, 0).sum())
    g = p.body.shape[0]
    r.node = {"frames_in": p.frames_in, "frames_out": sent, "ticks": g,
              "late_frames": p.late_frames, "duplicate_frames": p.duplicate_frames,
              "resyncs": p.resyncs, "errors": dict(p.errors),
              "operation_cycles": len(p.cycle_starts)}
    node_counts(r, p.frames_in)
    r.distance_km = distance_km(speed_sum)
    ok = np.ones((g, N_CORNERS), dtype=np.bool_) if p.ok is None else p.ok
    seen = [bool(ok[:, c].any()) for c in range(N_CORNERS)]
    log.conclude(seen)
    return r
