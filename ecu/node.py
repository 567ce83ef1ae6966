"""The ECU process around the firmware core: frames in, aligned ticks to EcuCore, frames out.

- `TickAligner` gathers the four corners' ACCEL frames by SAMPLE_TICK (unwrapped from 16 bits)
  and releases ticks in order, with no gaps: a tick is released when all four corners have
  delivered it, or once frames `window_ticks` newer have arrived (the missing corners get
  sample_ok False). Gaps up to `max_gap_ticks` are filled with all-missing ticks; a longer
  jump (the plant restarted) resynchronises.
- `EcuNode` feeds each released tick to `EcuCore.step` (sample_ok False for missing and
  E2E-bad corners; the latest RIDE_HEIGHT values, with ride_fresh True for a corner on the
  first step after a new E2E-valid frame whose SENSOR_STATUS is 0 and whose value for that
  corner is not at a 12-bit limit), sends DAMPER_STATUS_<C> every 100 ms of sample time
  (tick % 20 == 0), DTC_REPORT for each DTC whose status changed and for all DTCs every 1 s
  (tick % 200 == 0), starts an operation cycle on an IGNITION 0 -> 1 edge (or a new
  CYCLE_NUMBER), and hands the DTC snapshot to a store whenever it changes.

Nothing here reads the plant: only frames and the calibration.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any, NamedTuple, Protocol

import can

from dbc import CORNERS, codec
from ecu import io

N_CORNERS = len(CORNERS)
TICK_MODULO = 65536


def _ticks(message_name: str) -> int:
    """Sample ticks per cycle of `message_name` (DBC cycle times)."""
    cycle_ms = codec.message(message_name).cycle_time
    accel_ms = codec.message("ACCEL_FL").cycle_time
    assert cycle_ms and accel_ms and cycle_ms % accel_ms == 0
    return cycle_ms // accel_ms


STATUS_EVERY_TICKS = _ticks("DAMPER_STATUS_FL")  # 20
DTC_EVERY_TICKS = _ticks("DTC_REPORT")  # 200
SPEED_STALE_TICKS = 5 * 4  # VEHICLE_SPEED unknown after 5 missed 20 ms frames
RIDE_STALE_TICKS = 200  # RIDE_HEIGHT values older than 1 s are passed as 0 (and never fresh)


class AlignedTick(NamedTuple):
    tick: int  # unwrapped sample tick
    body_q4_11: tuple[int, int, int, int]
    wheel_q4_11: tuple[int, int, int, int]
    sample_ok: tuple[bool, bool, bool, bool]


class TickAligner:
    """Orders ACCEL samples of the four corners into complete, consecutive ticks."""

    def __init__(self, window_ticks: int = 2, max_gap_ticks: int = 200) -> None:
        self.window_ticks = window_ticks
        self.max_gap_ticks = max_gap_ticks
        self.pending: dict[int, list[tuple[int, int] | None]] = {}
        self.next_tick: int | None = None  # next tick to release
        self.newest: int | None = None  # newest unwrapped tick seen
        self.late_frames = 0
        self.duplicate_frames = 0
        self.resyncs = 0

    def unwrap(self, raw: int) -> int:
        """Unwrapped tick nearest to the newest seen."""
        if self.newest is None:
            return raw
        delta = ((raw - self.newest + TICK_MODULO // 2) % TICK_MODULO) - TICK_MODULO // 2
        return self.newest + delta

    def add(self, corner: int, sample_tick_raw: int, body_q4_11: int, wheel_q4_11: int
            ) -> list[AlignedTick]:
        """Take one valid sample; returns the ticks it completes (possibly none)."""
        tick = self.unwrap(sample_tick_raw)
        out: list[AlignedTick] = []
        if self.next_tick is None:
            self.next_tick = tick
        elif tick < self.next_tick:
            if self.next_tick - tick > self.max_gap_ticks:  # far in the past: plant restarted
                out += self.flush()
                self.resyncs += 1
                self.next_tick = tick
                self.newest = None
            else:
                self.late_frames += 1
                return out
        elif tick - self.next_tick > self.max_gap_ticks:
            out += self.flush()
            self.resyncs += 1
            self.next_tick = tick
        slots = self.pending.get(tick)
        if slots is None:
            slots = self.pending[tick] = [None] * N_CORNERS
        elif slots[corner] is not None:
            self.duplicate_frames += 1
            return out
        slots[corner] = (body_q4_11, wheel_q4_11)
        self.newest = tick if self.newest is None or tick > self.newest else self.newest
        out += self._release(final=False)
        return out

    def flush(self) -> list[AlignedTick]:
        """Release every pending tick (end of data)."""
        return self._release(final=True)

    def _release(self, final: bool) -> list[AlignedTick]:
        out: list[AlignedTick] = []
        nxt, newest = self.next_tick, self.newest
        if nxt is None or newest is None:
            return out
        pending, window = self.pending, self.window_ticks
        while nxt <= newest:
            slots = pending.get(nxt)
            # complete: no slot is None (identity test first, so tuples never compare)
            if not (final or newest - nxt >= window or (slots is not None
                                                        and None not in slots)):
                break
            if slots is not None:
                del pending[nxt]
            out.append(_tick(nxt, slots))
            nxt += 1
        self.next_tick = nxt
        return out


_NO_SAMPLES = (0, 0, 0, 0)
_ALL_OK = (True, True, True, True)
_NONE_OK = (False, False, False, False)


def _tick(tick: int, slots: list[tuple[int, int] | None] | None) -> AlignedTick:
    if slots is None:
        return AlignedTick(tick, _NO_SAMPLES, _NO_SAMPLES, _NONE_OK)
    a, b, c, d = slots
    if a is not None and b is not None and c is not None and d is not None:
        # the common case: all four corners delivered
        return AlignedTick(tick, (a[0], b[0], c[0], d[0]), (a[1], b[1], c[1], d[1]), _ALL_OK)
    body = tuple(s[0] if s else 0 for s in slots)
    wheel = tuple(s[1] if s else 0 for s in slots)
    ok = tuple(s is not None for s in slots)
    return AlignedTick(tick, body, wheel, ok)  # type: ignore[arg-type]


class Core(Protocol):
    """What EcuNode needs of ecu.core.pipeline.EcuCore."""

    def step(self, inp: Any) -> Any: ...
    def start_operation_cycle(self) -> None: ...
    def dtc_snapshot(self) -> tuple[int, ...]: ...


class EcuNode:
    """Frames in, EcuCore steps, frames out. `send` transmits; `save_snapshot` persists."""

    def __init__(
        self,
        core: Core,
        send: Callable[[can.Message], None],
        save_snapshot: Callable[[tuple[int, ...]], None] | None = None,
        core_input: Callable[..., Any] | None = None,
        warn: Callable[[str], None] | None = None,
    ) -> None:
        self.core = core
        self.send = send
        self.save_snapshot = save_snapshot
        self.core_input = core_input or _core_input_type()
        self.warn = warn or (lambda text: print(f"shockbench ecu: {text}", file=sys.stderr))
        self.aligner = TickAligner()
        self.receivers = io.Receivers()
        self.senders = io.Senders()
        self.speed_q9_7 = -1
        self.speed_tick: int | None = None
        self.ride_s12: tuple[int, int, int, int] = _NO_SAMPLES  # latest RIDE_HEIGHT values
        self.ride_valid: tuple[bool, bool, bool, bool] = _NONE_OK  # ... usable per corner
        self.ride_tick: int | None = None  # newest sample tick when it arrived
        self.ride_new = False  # a RIDE_HEIGHT frame arrived since the last core step
        self.ignition: bool | None = None
        self.cycle_number: int | None = None
        self.operation_cycles = 0
        self.last_output: Any = None
        self.last_dtc_status: tuple[int, ...] | None = None
        self.last_snapshot: tuple[int, ...] | None = None
        self.ticks = 0
        self.frames_in = 0
        self.frames_out = 0
        self.errors: dict[str, int] = {}

    # ---- input ---------------------------------------------------------------------------
    def on_frame(self, msg: can.Message) -> None:
        """Handle one received frame (bad frames are counted, never fatal)."""
        self.frames_in += 1
        arb = msg.arbitration_id
        try:
            if arb in io.ACCEL_IDS:
                s = io.decode_accel(msg, self.receivers)
                for tick in self.aligner.add(s.corner, s.sample_tick_raw, s.body_q4_11,
                                             s.wheel_q4_11):
                    self._step(tick)
            elif arb == io.RIDE_ID:
                self._on_ride_height(io.decode_ride_height_frame(msg, self.receivers))
            elif arb == io.SPEED_ID:
                self.speed_q9_7 = io.decode_speed(msg, self.receivers)
                self.speed_tick = self.aligner.newest
            elif arb == io.CYCLE_ID:
                self._on_cycle(io.decode_operation_cycle(msg, self.receivers))
            # other ids (our own outputs, foreign traffic) are not ours to read
        except io.FrameError as err:
            kind = type(err).__name__
            self.errors[kind] = self.errors.get(kind, 0) + 1
            if self.errors[kind] == 1:
                self.warn(f"{err} (further {kind}s are counted)")

    def on_idle(self) -> None:
        """No frame for a while: release what is pending."""
        for tick in self.aligner.flush():
            self._step(tick)

    def _on_ride_height(self, frame: io.RideHeightFrame) -> None:
        self.ride_s12 = frame.heights_s12
        self.ride_valid = io.ride_usable(frame)
        self.ride_tick = self.aligner.newest
        self.ride_new = True

    def _on_cycle(self, cycle: io.OperationCycle) -> None:
        new_cycle = cycle.ignition and (
            not self.ignition or cycle.cycle_number != self.cycle_number)
        if not cycle.ignition and self.ignition:
            self.on_idle()  # drive ended: finish its ticks and report
            self.report()
        self.ignition = cycle.ignition
        self.cycle_number = cycle.cycle_number
        if new_cycle:
            self.core.start_operation_cycle()
            self.operation_cycles += 1
            self._persist()

    # ---- core ----------------------------------------------------------------------------
    def _step(self, t: AlignedTick) -> None:
        speed = self.speed_at(t.tick)
        ride, fresh = self.ride_s12, _NONE_OK
        if self.ride_tick is None or t.tick - self.ride_tick > RIDE_STALE_TICKS:
            ride = _NO_SAMPLES
        elif self.ride_new:
            fresh = self.ride_valid
        self.ride_new = False  # fresh once: on the first step after the frame
        out = self.core.step(self.core_input(
            tick=t.tick, body_q4_11=t.body_q4_11, wheel_q4_11=t.wheel_q4_11,
            sample_ok=t.sample_ok, speed_q9_7=speed, ride_height_s12=ride, ride_fresh=fresh))
        self.ticks += 1
        self.last_output = out
        dtc_status = tuple(out.dtc_status)
        first = self.last_dtc_status is None
        changed = not first and dtc_status != self.last_dtc_status
        if t.tick % STATUS_EVERY_TICKS == 0:
            self._send_damper_status()
        if first or t.tick % DTC_EVERY_TICKS == 0:
            self._send_dtcs(None)
        elif changed:
            self._send_dtcs(self.last_dtc_status)
        self.last_dtc_status = dtc_status
        if first or changed:
            self._persist()

    def speed_at(self, tick: int | None) -> int:
        """The VEHICLE_SPEED raw the core is given at ``tick``: the latest, or -1 when none
        arrived within SPEED_STALE_TICKS before it."""
        if self.speed_tick is None or tick is None or tick - self.speed_tick > SPEED_STALE_TICKS:
            return -1
        return self.speed_q9_7

    # ---- output --------------------------------------------------------------------------
    def _send_damper_status(self) -> None:
        fitted = getattr(self.core, "fitted", None)
        for corner, status in enumerate(self.last_output.corners):
            if fitted is None or fitted[corner]:  # a corner coded as not fitted has none
                self._send(io.encode_damper_status(corner, status, self.senders))

    def _send_dtcs(self, before: tuple[int, ...] | None) -> None:
        """DTC_REPORT for every DTC (before None) or those whose status differs from before."""
        out = self.last_output
        total = len(out.dtc_codes)
        for index, (code, status) in enumerate(zip(out.dtc_codes, out.dtc_status, strict=True)):
            if before is not None and before[index] == status:
                continue
            self._send(io.encode_dtc_report(index, code, status, total, out.amber_lamp,
                                            self.senders))

    def dtcs_changed(self, status: tuple[int, ...], amber_lamp: bool) -> None:
        """The event memory changed outside a step (ClearDiagnosticInformation): send a
        DTC_REPORT for every DTC whose status changed, and persist at once."""
        if self.last_output is not None:
            before = self.last_dtc_status or tuple(self.last_output.dtc_status)
            self.last_output = self.last_output._replace(dtc_status=status,
                                                         amber_lamp=amber_lamp)
            self._send_dtcs(before)
            self.last_dtc_status = tuple(status)
        self._persist()

    def report(self) -> None:
        """Send the current status of every corner and every DTC now."""
        if self.last_output is not None:
            self._send_damper_status()
            self._send_dtcs(None)

    def _send(self, msg: can.Message) -> None:
        self.send(msg)
        self.frames_out += 1

    def _persist(self) -> None:
        if self.save_snapshot is None:
            return
        snapshot = tuple(self.core.dtc_snapshot())
        if snapshot != self.last_snapshot:
            self.save_snapshot(snapshot)
            self.last_snapshot = snapshot

    def finish(self) -> None:
        """End of the process: step what is pending, send a last status, persist."""
        self.on_idle()
        self.report()
        self._persist()

    def summary(self) -> dict[str, Any]:
        a = self.aligner
        return {
            "frames_in": self.frames_in, "frames_out": self.frames_out, "ticks": self.ticks,
            "late_frames": a.late_frames, "duplicate_frames": a.duplicate_frames,
            "resyncs": a.resyncs, "errors": dict(self.errors),
            "operation_cycles": self.operation_cycles,
        }


def _core_input_type() -> Callable[..., Any]:
    from ecu.core.pipeline import CoreInput  # the ECU engineers' contract

    return CoreInput
