"""Replay: the live ECU's frame processing (`ecu.node.EcuNode`) over a log, without a bus.

Streaming engine (`replay_streaming`, the reference): the frames of the log go, in file
order, through the same receive filter the live process (`shockbench ecu`) sets on its bus,
into the same `EcuNode` around the same `EcuCore`, built by the same function
(`tools.cmd_ecu.build_core`), so a replay produces the frames the live ECU sent, bit for bit.
The only live behaviour that depends on wall time, releasing pending ticks when no frame
arrived for `IDLE_FLUSH_S`, is reproduced from the log's timestamps. Nothing here decodes
inputs itself: E2E checks, gaps, late / duplicate samples and frames of unknown ids are the
node's business, counted by it.

`replay_file(..., engine="auto")` runs the batch engine (`tools.replay.fast`: the same
result, the core stepped by `ecu.batch.BatchEcu`) unless the log or the core needs this one.
`OutputLog` (what the ECU's output frames tell) is shared by both engines.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import Any

import can
import numpy as np

from dbc import CORNERS, accel_sample_rate_hz, codec, load_database
from ecu import io, uds_transport
from ecu.node import STATUS_EVERY_TICKS, EcuNode
from tools.dashboard.dtc import dtc_text
from tools.replay.logread import ReadStats, read_log

STATUS_IDS: dict[int, int] = {
    codec.message(f"DAMPER_STATUS_{c}").frame_id: i for i, c in enumerate(CORNERS)
}
DTC_ID = codec.message("DTC_REPORT").frame_id
OUTPUT_IDS = io.TX_IDS  # DAMPER_STATUS_<C> and DTC_REPORT
STATE_NAMES: dict[int, str] = codec.damper_state_names()
VALID_ESTIMATE_STATES = frozenset(k for k, v in STATE_NAMES.items() if v in ("OK", "WORN"))
CDTC = 0x08  # ISO 14229-1 confirmedDTC status bit
HEALTH_ONE_Q15 = 1 << 15
TICK_S = 1.0 / accel_sample_rate_hz()
BUS_RATE_HZ = float(accel_sample_rate_hz())
TICK_RATE_TOLERANCE = 0.1  # a log whose ticks run 10 % off its clock gets a warning
MIN_RATE_INTERVALS = 10  # DAMPER_STATUS intervals needed to tell the tick rate
DIAGNOSTIC_IDS = uds_transport.DIAGNOSTIC_IDS  # UDS on ISO-TP (data frames), outside the DBC
KNOWN_IDS = frozenset((m.frame_id, m.is_extended_frame) for m in load_database().messages)


def _rx_ids() -> frozenset[int]:
    """Standard ids the live ECU's bus filters let through (python-can filter semantics:
    ``(id ^ can_id) & can_mask == 0`` and the extended flag matches)."""
    from tools.cmd_ecu import RX_FILTERS

    return frozenset(
        i for i in range(0x800)
        if any((i ^ f["can_id"]) & f["can_mask"] == 0 and not f.get("extended", False)
               for f in RX_FILTERS)
    )


def _idle_flush_s() -> float:
    from tools.cmd_ecu import IDLE_FLUSH_S

    return float(IDLE_FLUSH_S)


dtc_name = dtc_text  # SAE J2012 text of a 3-byte ISO 14229 DTC: 0x5A0092 -> 'C1A00-92'


def damper_dtc_code(corner: int) -> int:
    """The "service damper" DTC of corner 0..3 (the ECU's fixed DTC table)."""
    from ecu.core.dtc import DtcKind, dtc_code

    return dtc_code(DtcKind.DAMPER, corner)


class _CoreTap:
    """Passes every call to the core; notes the corners with valid samples and sums the
    speed the core was given (for distance)."""

    def __init__(self, core: Any) -> None:
        self.core = core
        self.speed_sum_q9_7 = 0  # sum over ticks of the known speed, km/h * 128
        self.seen = [False] * len(CORNERS)  # corner delivered at least one valid sample
        self._all_seen = False
        self.fitted = getattr(core, "fitted", None)  # the variant coding, for EcuNode

    def step(self, inp: Any) -> Any:
        if inp.speed_q9_7 > 0:
            self.speed_sum_q9_7 += inp.speed_q9_7
        if not self._all_seen:
            for c, ok in enumerate(inp.sample_ok):
                if ok:
                    self.seen[c] = True
            self._all_seen = all(self.seen)
        return self.core.step(inp)

    def start_operation_cycle(self) -> None:
        self.core.start_operation_cycle()

    def dtc_snapshot(self) -> tuple[int, ...]:
        return self.core.dtc_snapshot()  # type: ignore[no-any-return]

    def distance_km(self) -> float:
        return distance_km(self.speed_sum_q9_7)


class _CNodeTap:
    """`_CoreTap`'s view of the C node (ecu.c_node.CNode), whose library taps its core."""

    def __init__(self, node: Any) -> None:
        self.node = node
        self.fitted = node.fitted

    @property
    def seen(self) -> list[bool]:
        return self.node.seen  # type: ignore[no-any-return]

    def distance_km(self) -> float:
        return distance_km(self.node.speed_sum_q9_7())


def distance_km(speed_sum_q9_7: int) -> float:
    """Distance of ticks whose known speeds (km/h * 128) sum to `speed_sum_q9_7`."""
    return speed_sum_q9_7 / 128.0 * TICK_S / 3600.0


@dataclass
class CornerResult:
    health_pct: float | None = None
    state: str = "INIT"
    service_damper: bool = False
    confirmed_at_s: float | None = None
    distance_km: float | None = None

    def as_dict(self) -> dict[str, Any]:
        return {"health_pct": self.health_pct, "state": self.state,
                "service_damper": self.service_damper, "confirmed_at_s": self.confirmed_at_s,
                "distance_km": self.distance_km}


def tick_rate_warnings(rate: float | None) -> list[str]:
    """The warning for a `ReplayResult.tick_rate_hz` more than TICK_RATE_TOLERANCE off the
    bus rate (none for None)."""
    out = []
    if rate is not None and abs(rate / BUS_RATE_HZ - 1.0) > TICK_RATE_TOLERANCE:
        out.append(f"SAMPLE_TICK advances {rate:.4g} times per second of log time, not "
                   f"{BUS_RATE_HZ:g}: either the log's clock ran at another speed than "
                   f"real time (a bench run with --speedup: the result holds), or the "
                   f"samples were not taken at {BUS_RATE_HZ:g} Hz, which the ECU's "
                   f"filters assume (the result does not hold: resample them with "
                   f"import-csv or import-log)")
    return out


@dataclass
class ReplayResult:
    """Everything a replay found; `as_json()` is what `shockbench replay --json` prints."""

    stats: ReadStats
    frames_used: int = 0
    e2e_errors: int = 0
    unknown_frames: int = 0  # ids the DBC does not know (nor the UDS ids)
    diagnostic_frames: int = 0  # UDS on ISO-TP at the default ids (DIAGNOSTIC_IDS)
    frames_other: int = 0  # DBC frames the ECU does not receive (e.g. its own outputs)
    log_start: float | None = None
    log_duration_s: float = 0.0
    corners: dict[str, CornerResult] = field(default_factory=dict)
    dtcs: dict[int, dict[str, Any]] = field(default_factory=dict)  # by DTC_INDEX
    amber_lamp: bool = False
    distance_km: float = 0.0
    node: dict[str, Any] = field(default_factory=dict)  # EcuNode.summary()
    outputs: list[can.Message] = field(default_factory=list)  # the ECU's frames, in order
    recorded_outputs: list[can.Message] = field(default_factory=list)  # ECU frames in the log
    timeline: dict[str, list[tuple[float, float | None]]] = field(default_factory=dict)
    engine: str = "streaming"  # "batch": tools.replay.fast; "streaming": EcuNode + EcuCore;
    # "c-node": the C node and core (ecu.c_node)
    engine_reason: str | None = None  # why auto mode ran the streaming engine
    corners_without_samples: list[str] = field(default_factory=list)  # FL .. RR, none valid

    @property
    def tick_rate_hz(self) -> float | None:
        """SAMPLE_TICKs per second of log time, from the DAMPER_STATUS frames (one per
        STATUS_EVERY_TICKS ticks, stamped with the log time that released them): the median
        over a corner's intervals, so pauses and bursts do not move it; None with fewer than
        MIN_RATE_INTERVALS of them."""
        times = max(self.timeline.values(), key=len, default=[])
        if len(times) <= MIN_RATE_INTERVALS:
            return None
        dt = np.diff(np.array([t for t, _ in times]))
        dt = dt[dt > 0]
        return float(STATUS_EVERY_TICKS / np.median(dt)) if len(dt) else None

    def as_json(self) -> dict[str, Any]:
        s = self.stats
        rate = self.tick_rate_hz
        return {
            "file": s.path,
            "engine": self.engine,
            "engine_reason": self.engine_reason,
            "frames_read": s.frames_read,
            "frames_used": self.frames_used,
            "e2e_errors": self.e2e_errors,
            "malformed_lines": s.malformed_lines,
            "first_malformed": s.first_bad,
            "unknown_frames": self.unknown_frames,
            "diagnostic_frames": self.diagnostic_frames,
            "frames_other": self.frames_other,
            "error_frames": s.error_frames,
            "remote_frames": s.remote_frames,
            "fd_frames": s.fd_frames,
            "timestamps_backwards": s.timestamps_backwards,
            "log_duration_s": round(self.log_duration_s, 6),
            "distance_km": round(self.distance_km, 6),
            "ticks": self.node.get("ticks", 0),
            "ecu": self.node,
            "corners": {c: r.as_dict() for c, r in self.corners.items()},
            "dtcs": [self.dtcs[i] for i in sorted(self.dtcs)],
            "amber_lamp": self.amber_lamp,
            "corners_without_samples": self.corners_without_samples,
            "tick_rate_hz": None if rate is None else round(rate, 1),
            "warnings": tick_rate_warnings(rate),
        }


class OutputLog:
    """What the replay learns from the ECU's output frames (shared by both engines):
    `emit(msg, now, distance_km)` notes one sent frame at log time `now`; `conclude` fills
    the per-corner results at the end."""

    def __init__(self, result: ReplayResult, keep_outputs: bool) -> None:
        self.result = result
        self.keep_outputs = keep_outputs
        self._damper_codes = {damper_dtc_code(c): c for c in range(len(CORNERS))}
        self._last_status: list[tuple[int, int] | None] = [None] * len(CORNERS)

    def emit(self, msg: can.Message, now: float, distance: Callable[[], float]) -> None:
        msg.timestamp = now
        if self.keep_outputs:
            self.result.outputs.append(msg)
        signals = codec.decode(msg, check_crc=False).signals
        t_s = now - (self.result.log_start or 0.0)
        corner = STATUS_IDS.get(msg.arbitration_id)
        if corner is not None:
            state, health = signals["STATE"], signals["HEALTH"]
            self._last_status[corner] = (state, health)
            pct = health * 100.0 / HEALTH_ONE_Q15 if state in VALID_ESTIMATE_STATES else None
            self.result.timeline.setdefault(CORNERS[corner], []).append((t_s, pct))
            return
        code, status = signals["DTC_CODE"], signals["DTC_STATUS"]
        self.result.dtcs[signals["DTC_INDEX"]] = {
            "index": signals["DTC_INDEX"], "code": dtc_name(code), "code_hex": f"0x{code:06X}",
            "status": status, "status_hex": f"0x{status:02X}",
            "confirmed": bool(status & CDTC),
        }
        self.result.amber_lamp = bool(signals["AMBER_LAMP"])
        c = self._damper_codes.get(code)
        if c is not None and status & CDTC:
            cr = self.result.corners.setdefault(CORNERS[c], CornerResult())
            if cr.confirmed_at_s is None:
                cr.confirmed_at_s = round(t_s, 6)
                cr.distance_km = round(distance(), 6)

    def conclude(self, seen: list[bool], fitted: Sequence[bool] | None = None) -> None:
        """Per-corner results for the corners that delivered a valid sample (`seen`) and
        are fitted (`fitted`, the core's variant coding; None: all); the corners without a
        valid sample, whatever the coding."""
        r = self.result
        r.corners_without_samples = [n for n, s in zip(CORNERS, seen, strict=True) if not s]
        if fitted is not None:  # a corner not fitted reports nothing, whatever the log holds
            seen = [s and f for s, f in zip(seen, fitted, strict=True)]
        corners: dict[str, CornerResult] = {}
        for c in (c for c, yes in enumerate(seen) if yes):
            name = CORNERS[c]
            cr = r.corners.get(name) or CornerResult()
            last = self._last_status[c]
            if last is not None:
                state, health = last
                cr.state = STATE_NAMES.get(state, str(state))
                cr.health_pct = (round(health * 100.0 / HEALTH_ONE_Q15, 3)
                                 if state in VALID_ESTIMATE_STATES else None)
            code = damper_dtc_code(c)
            final = [d for d in r.dtcs.values() if d["code_hex"] == f"0x{code:06X}"]
            cr.service_damper = bool(final and final[-1]["confirmed"])
            corners[name] = cr
        r.corners = corners


def node_counts(result: ReplayResult, frames_fed: int) -> None:
    """`e2e_errors` and `frames_used` from the node summary in `result.node`."""
    r = result
    errors = r.node["errors"]
    r.e2e_errors = sum(n for k, n in errors.items() if k.startswith("E2E"))
    r.frames_used = (frames_fed - sum(errors.values()) - r.node["late_frames"]
                     - r.node["duplicate_frames"])


class Replayer:
    """Feeds frames to an EcuNode as the live process would; collects what it sends.

    `feed(msg)` one frame at a time (file order); `finish()` ends the run like a stopped
    ECU process and returns the result.
    """

    def __init__(self, core: Any, keep_outputs: bool = False, keep_recorded: bool = False,
                 warn: Callable[[str], None] | None = None, c_node: bool = False) -> None:
        self.tap: _CoreTap | _CNodeTap
        self.node: Any
        if c_node:  # the C node and core of `core`'s calibration (ecu.c_node)
            from ecu.c_node import CNode

            cnode = CNode.from_core(core, self._on_output)
            self.tap, self.node = _CNodeTap(cnode), cnode
        else:
            self.tap = _CoreTap(core)
            self.node = EcuNode(self.tap, self._on_output, save_snapshot=None,
                                warn=warn or (lambda text: None))
        self.keep_outputs = keep_outputs
        self.keep_recorded = keep_recorded
        self.rx_ids = _rx_ids()
        self.idle_flush_s = _idle_flush_s()
        self.stats = ReadStats("")
        self.result = ReplayResult(self.stats)
        self.log = OutputLog(self.result, keep_outputs)
        self.now = 0.0  # log time of the frame being processed (monotonic)
        self.last_rx: float | None = None
        self.fed = 0

    # ---- input ---------------------------------------------------------------------------
    def feed(self, msg: can.Message) -> None:
        r = self.result
        ts = msg.timestamp
        if r.log_start is None:
            r.log_start = ts
            self.now = ts
        elif ts > self.now:
            self.now = ts
        if msg.is_error_frame:
            return
        arb = msg.arbitration_id
        if not msg.is_extended_id and arb in self.rx_ids:
            if self.last_rx is not None and ts - self.last_rx > self.idle_flush_s:
                self.node.on_idle()  # the live ECU's receive timeout
            self.last_rx = ts if self.last_rx is None or ts > self.last_rx else self.last_rx
            self.fed += 1
            self.node.on_frame(msg)
        elif (arb, msg.is_extended_id) not in KNOWN_IDS:
            if not msg.is_extended_id and not msg.is_remote_frame and arb in DIAGNOSTIC_IDS:
                r.diagnostic_frames += 1
            else:
                r.unknown_frames += 1
        else:
            r.frames_other += 1
            if self.keep_recorded and not msg.is_extended_id and arb in OUTPUT_IDS:
                r.recorded_outputs.append(msg)

    def feed_all(self, frames: Iterable[can.Message]) -> None:
        for msg in frames:
            self.feed(msg)

    # ---- output --------------------------------------------------------------------------
    def _on_output(self, msg: can.Message) -> None:
        self.log.emit(msg, self.now, self.tap.distance_km)

    # ---- end -----------------------------------------------------------------------------
    def finish(self) -> ReplayResult:
        node = self.node
        node.finish()
        r = self.result
        r.node = node.summary()
        node_counts(r, self.fed)
        r.distance_km = self.tap.distance_km()
        r.log_duration_s = self.now - r.log_start if r.log_start is not None else 0.0
        self.log.conclude(self.tap.seen, self.tap.fitted)
        return r


def build_core(calibration: Path | None = None, corners: str | None = None) -> Any:
    """The EcuCore the live `shockbench ecu` runs, with a fresh DTC memory; `corners`: the
    `--corners` variant coding (default all four fitted)."""
    from tools.cmd_ecu import build_core as ecu_build_core

    return ecu_build_core(argparse.Namespace(calibration=calibration, corners=corners), None)


ENGINES = ("auto", "batch", "c", "c-node", "streaming")
# auto: below this file size the streaming engine finishes before the batch engine has
# loaded its numba kernel (~1 s per process; ~20k frames of candump text)
AUTO_BATCH_MIN_BYTES = 1_000_000


def replay_file(path: str | PathLike[str], core: Any | None = None,
                keep_outputs: bool = False, keep_recorded: bool = False,
                calibration: Path | None = None, engine: str = "auto") -> ReplayResult:
    """Replay the log at `path` through a fresh ECU (or `core`) as fast as possible.

    engine "streaming": every frame through EcuNode and EcuCore (the reference); "batch":
    `tools.replay.fast` (the same result for a regular log, `Irregular` otherwise); "c": the
    same with the C core (c/shockbench_core.h, compiled here) instead of the numba kernel;
    "c-node": every frame through the C node and core (c/shockbench_node.h, compiled here),
    the whole C firmware apart from UDS; "auto": batch for a log of at least
    AUTO_BATCH_MIN_BYTES that allows it, else streaming (`engine_reason` says why)."""
    if engine not in ENGINES:
        raise ValueError(f"engine {engine!r} is not one of {', '.join(ENGINES)}")
    core = core if core is not None else build_core(calibration)
    reason = None
    size = _file_size(path)
    if engine == "auto" and size is not None and size < AUTO_BATCH_MIN_BYTES:
        engine = "streaming"
        reason = (f"small log ({size} bytes): streaming is faster than loading the batch "
                  "ECU")
    if engine == "c-node":
        from ecu.c_core import CCoreError
        from tools.replay.fast import Irregular

        try:
            result = replay_streaming(path, core, keep_outputs=keep_outputs,
                                      keep_recorded=keep_recorded, c_node=True)
        except CCoreError as err:
            raise Irregular(f"the C node cannot run here: {err}") from None
        result.engine = "c-node"
        return result
    if engine != "streaming":
        from tools.replay.fast import Irregular, replay_batch

        try:
            return replay_batch(path, core, keep_outputs=keep_outputs,
                                keep_recorded=keep_recorded,
                                form="c" if engine == "c" else "numba")
        except Irregular as err:
            if engine in ("batch", "c"):
                raise
            reason = str(err)
    result = replay_streaming(path, core, keep_outputs=keep_outputs,
                              keep_recorded=keep_recorded)
    result.engine_reason = reason
    return result


def _file_size(path: str | PathLike[str]) -> int | None:
    try:
        return Path(path).stat().st_size
    except OSError:
        return None  # the reader names the problem


def replay_streaming(path: str | PathLike[str], core: Any, keep_outputs: bool = False,
                     keep_recorded: bool = False, c_node: bool = False) -> ReplayResult:
    """Every frame of the log at `path` through EcuNode around `core` (c_node: through the
    C node and core of its calibration, c/shockbench_node.h)."""
    replayer = Replayer(core, keep_outputs=keep_outputs, keep_recorded=keep_recorded,
                        c_node=c_node)
    stats = ReadStats(str(path))
    replayer.stats = stats
    replayer.result.stats = stats
    feed = replayer.feed
    for msg in read_log(path, stats):
        feed(msg)
    return replayer.finish()
