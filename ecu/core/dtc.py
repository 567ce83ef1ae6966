"""Diagnostic event memory: ISO 14229-1 DTC status bytes with AUTOSAR Dem-style
counter-based debouncing, operation cycles, confirmation, healing, aging and clear.

The DTC table is fixed (see docs/dtc.md): per corner a "service damper" DTC and the sensor /
load plausibility DTCs that inhibit it, so a bad sensor never produces a service damper.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple

from ecu.core.fixmath import U8_MAX, ssat

# ISO 14229-1 DTCStatusMask bits
TF = 0x01  # testFailed
TFTOC = 0x02  # testFailedThisOperationCycle
PDTC = 0x04  # pendingDTC
CDTC = 0x08  # confirmedDTC
TNCSLC = 0x10  # testNotCompletedSinceLastClear
TFSLC = 0x20  # testFailedSinceLastClear
TNCTOC = 0x40  # testNotCompletedThisOperationCycle
WIR = 0x80  # warningIndicatorRequested

#: Status after ClearDiagnosticInformation or on a fresh memory (ISO 14229-1 D.2).
STATUS_CLEARED = TNCSLC | TNCTOC

N_CORNERS = 4
SNAPSHOT_VERSION = 1
_HEADER_WORDS = 3  # version, number of DTCs, ignition flag
_WORDS_PER_DTC = 5  # status, debounce counter, failed cycles, healing cycles, aging cycles


class Report(IntEnum):
    """A monitor's result for one tick (AUTOSAR Dem_EventStatusType plus "not complete").

    PREPASSED / PREFAILED move the debounce counter by a step; PASSED / FAILED are
    already qualified and set it to the threshold; NOT_COMPLETE (the monitor has no valid
    verdict: missing data, enable conditions not met) freezes the counter.
    """

    NOT_COMPLETE = 0
    PREPASSED = 1
    PREFAILED = 2
    PASSED = 3
    FAILED = 4


class DtcKind(IntEnum):
    """DTC types; table index = kind * 4 + corner (corner 0..3 = FL FR RL RR)."""

    DAMPER = 0
    FRAME_LOST = 1
    FRAME_E2E = 2
    BODY_STUCK = 3
    BODY_SATURATED = 4
    BODY_LEVEL = 5
    WHEEL_STUCK = 6
    WHEEL_SATURATED = 7
    WHEEL_LEVEL = 8
    LOAD = 9
    RIDE_HEIGHT = 10


#: Sensor / load kinds, in the order of a corner's plausibility result tuple.
SENSOR_KINDS: tuple[DtcKind, ...] = (
    DtcKind.FRAME_LOST,
    DtcKind.FRAME_E2E,
    DtcKind.BODY_STUCK,
    DtcKind.BODY_SATURATED,
    DtcKind.BODY_LEVEL,
    DtcKind.WHEEL_STUCK,
    DtcKind.WHEEL_SATURATED,
    DtcKind.WHEEL_LEVEL,
)

# SAE J2012 two-byte code group (C1A0x .. C1A5x, manufacturer range C1xxx) and ISO 15031-6 /
# J2012-DA failure-type byte of each kind; see docs/dtc.md for the reasoning.
_KIND_GROUP_FTB: dict[DtcKind, tuple[int, int]] = {
    DtcKind.DAMPER: (0x0, 0x92),  # performance or incorrect operation
    DtcKind.FRAME_LOST: (0x1, 0x87),  # missing message
    DtcKind.FRAME_E2E: (0x1, 0x83),  # value of signal protection calculation incorrect
    DtcKind.BODY_STUCK: (0x2, 0x2A),  # signal stuck in range
    DtcKind.BODY_SATURATED: (0x2, 0x22),  # signal amplitude > maximum
    DtcKind.BODY_LEVEL: (0x2, 0x28),  # signal bias level out of range / zero adjustment
    DtcKind.WHEEL_STUCK: (0x3, 0x2A),
    DtcKind.WHEEL_SATURATED: (0x3, 0x22),
    DtcKind.WHEEL_LEVEL: (0x3, 0x28),
    DtcKind.LOAD: (0x4, 0x64),  # signal plausibility failure
    DtcKind.RIDE_HEIGHT: (0x5, 0x64),  # signal plausibility failure (against the travel)
}
_C1A00 = 0x5A00  # 'C' = 01, '1' = 01, 'A' = 1010, '0', '0' (SAE J2012 bit layout)


def dtc_code(kind: DtcKind, corner: int) -> int:
    """The 3-byte ISO 14229-1 DTC (J2012 code << 8 | failure-type byte)."""
    if not 0 <= corner < N_CORNERS:
        raise ValueError(f"corner index must be 0..3, got {corner}")
    group, ftb = _KIND_GROUP_FTB[kind]
    return ((_C1A00 + (group << 4) + corner) << 8) | ftb


@dataclass(frozen=True)
class DebounceParams:
    """Counter-based debouncing (AUTOSAR DemDebounceCounterBased), counter in s16.

    PREFAILED adds ``inc_step`` (after jumping up to ``jump_up_value`` if ``jump_up`` and the
    counter is below it); PREPASSED subtracts ``dec_step`` (after jumping down to
    ``jump_down_value`` if ``jump_down`` and the counter is above it). The counter is
    clamped to ``[pass_threshold, fail_threshold]``; reaching a threshold qualifies the
    test result. Steps are 1..32767, ``pass_threshold < jump values < fail_threshold``.
    """

    inc_step: int = 1
    dec_step: int = 1
    fail_threshold: int = 1
    pass_threshold: int = -1
    jump_down: bool = False
    jump_down_value: int = 0
    jump_up: bool = False
    jump_up_value: int = 0

    def __post_init__(self) -> None:
        for name in ("inc_step", "dec_step"):
            v = getattr(self, name)
            if not 1 <= v <= 0x7FFF:
                raise ValueError(f"debounce {name} must be 1..32767, got {v}")
        if not 1 <= self.fail_threshold <= 0x7FFF:
            raise ValueError(f"debounce fail_threshold must be 1..32767, got {self.fail_threshold}")
        if not -0x8000 <= self.pass_threshold <= -1:
            raise ValueError(f"debounce pass_threshold must be <= -1, got {self.pass_threshold}")
        for name in ("jump_down_value", "jump_up_value"):
            v = getattr(self, name)
            if not self.pass_threshold < v < self.fail_threshold:
                raise ValueError(f"debounce {name} must lie strictly between the thresholds")


@dataclass(frozen=True)
class CycleParams:
    """Operation-cycle counters (Dem failure cycle / healing / aging thresholds), all 1..255.

    ``confirm_cycles``: consecutive failed cycles (no passed-only cycle between) to confirm;
    ``heal_cycles``: passed cycles without failure to switch the warning indicator off;
    ``age_cycles``: passed cycles without failure to clear confirmedDTC (>= heal_cycles);
    ``warning_indicator``: whether a confirmed DTC requests the amber lamp.
    """

    confirm_cycles: int = 1
    heal_cycles: int = 3
    age_cycles: int = 40
    warning_indicator: bool = True

    def __post_init__(self) -> None:
        for name in ("confirm_cycles", "heal_cycles", "age_cycles"):
            v = getattr(self, name)
            if not 1 <= v <= U8_MAX:
                raise ValueError(f"{name} must be 1..255, got {v}")
        if self.age_cycles < self.heal_cycles:
            raise ValueError("age_cycles must be >= heal_cycles (lamp off before aging)")


@dataclass(frozen=True)
class KindParams:
    debounce: DebounceParams
    cycles: CycleParams


@dataclass(frozen=True)
class DtcConfig:
    """Per-kind parameters (tuple indexed by DtcKind) and the damper enable rule."""

    kinds: tuple[KindParams, ...]
    #: the damper test of a corner runs only after every sensor test of that corner has
    #: completed (a qualified result) in this operation cycle.
    damper_requires_sensor_tests_complete: bool = True

    def __post_init__(self) -> None:
        if len(self.kinds) != len(DtcKind):
            raise ValueError(f"DtcConfig needs {len(DtcKind)} kind entries, got {len(self.kinds)}")


def default_config() -> DtcConfig:
    """Defaults documented in docs/dtc.md (ticks are 5 ms samples)."""
    frame_lost = KindParams(  # monitor says PREFAILED after 20 missing ticks; +20 more ticks
        DebounceParams(1, 1, 20, -20, jump_down=True), CycleParams(1, 3, 40)
    )
    frame_e2e = KindParams(  # per 1 s window; 3 bad windows in a row
        DebounceParams(1, 1, 3, -3, jump_down=True), CycleParams(1, 3, 40)
    )
    stuck = KindParams(  # per tick once the raw is unchanged for 100 ticks: +100 more
        DebounceParams(1, 1, 100, -100, jump_down=True), CycleParams(1, 3, 40)
    )
    saturated = KindParams(  # per tick: +4 when at full scale, -1 otherwise (> 20 % duty)
        DebounceParams(4, 1, 200, -200), CycleParams(1, 3, 40)
    )
    level = KindParams(  # per ~10 s window; 2 bad windows in a row
        DebounceParams(1, 1, 2, -2, jump_down=True), CycleParams(1, 3, 40)
    )
    load = KindParams(  # per estimator window; 30 bad windows in a row (a load persists,
        # an estimate settling or stiffened for a while does not); stored, no lamp: a heavy
        # load is not a fault. Any bad window still inhibits the damper test at once.
        DebounceParams(1, 1, 30, -2, jump_down=True), CycleParams(1, 3, 40, warning_indicator=False)
    )
    ride_height = KindParams(  # per ride-monitor window (~20 s); 2 bad windows in a row;
        # stored, no lamp: the damper test goes on without the ride heights
        DebounceParams(1, 1, 2, -2, jump_down=True), CycleParams(1, 3, 40, warning_indicator=False)
    )
    damper = KindParams(  # per estimator window verdict: net 3 worn windows, no jumps
        DebounceParams(1, 1, 3, -3), CycleParams(1, 3, 40)
    )
    by_kind = {
        DtcKind.DAMPER: damper,
        DtcKind.FRAME_LOST: frame_lost,
        DtcKind.FRAME_E2E: frame_e2e,
        DtcKind.BODY_STUCK: stuck,
        DtcKind.BODY_SATURATED: saturated,
        DtcKind.BODY_LEVEL: level,
        DtcKind.WHEEL_STUCK: stuck,
        DtcKind.WHEEL_SATURATED: saturated,
        DtcKind.WHEEL_LEVEL: level,
        DtcKind.LOAD: load,
        DtcKind.RIDE_HEIGHT: ride_height,
    }
    return DtcConfig(kinds=tuple(by_kind[k] for k in DtcKind))


class DtcEntry(NamedTuple):
    table_index: int
    kind: DtcKind
    corner: int
    code: int


DTC_TABLE: tuple[DtcEntry, ...] = tuple(
    DtcEntry(int(k) * N_CORNERS + c, k, c, dtc_code(k, c))
    for k in DtcKind
    for c in range(N_CORNERS)
)
N_DTC = len(DTC_TABLE)
SNAPSHOT_WORDS = _HEADER_WORDS + _WORDS_PER_DTC * N_DTC  # len(DtcManager.snapshot())
DTC_CODES: tuple[int, ...] = tuple(e.code for e in DTC_TABLE)


def dtc_index(kind: DtcKind, corner: int) -> int:
    return int(kind) * N_CORNERS + corner


class DtcManager:
    """The event memory: one status byte, one s16 debounce counter and three u8 cycle
    counters per DTC of ``DTC_TABLE``.

    Power-up starts an operation cycle (a restored memory first finishes the stored one);
    ``set_ignition(False)`` ends it, ``set_ignition(True)`` after that starts the next.
    Reports outside an operation cycle count as NOT_COMPLETE.

    Scaling and overflow: counters are clamped (debounce to its thresholds, cycle counters
    to 255); nothing wraps.
    """

    __slots__ = (
        "config",
        "status_u8",
        "debounce_s16",
        "failed_cycles_u8",
        "healing_cycles_u8",
        "aging_cycles_u8",
        "ignition_on",
        "tf_rose",
        "n_tf_rose_u8",
        "dtc_setting_on",
    )

    def __init__(self, config: DtcConfig | None = None, snapshot: Sequence[int] | None = None):
        self.config = config if config is not None else default_config()
        self.status_u8 = [STATUS_CLEARED] * N_DTC
        self.debounce_s16 = [0] * N_DTC
        self.failed_cycles_u8 = [0] * N_DTC
        self.healing_cycles_u8 = [0] * N_DTC
        self.aging_cycles_u8 = [0] * N_DTC
        self.ignition_on = True
        # testFailed rose since the last `take_tf_rises` (the freeze-frame trigger)
        self.tf_rose = [False] * N_DTC
        self.n_tf_rose_u8 = 0
        # ControlDTCSetting (UDS 0x85): off freezes every DTC against monitor reports until
        # it is switched on again (a restart switches it on: it is not persisted)
        self.dtc_setting_on = True
        if snapshot is not None:
            self._restore(snapshot)
            if self.ignition_on:
                self._end_cycle()  # the stored cycle ended with the power
        self.ignition_on = True
        self._start_cycle()

    # -- operation cycles -------------------------------------------------------------
    def set_ignition(self, on: bool) -> None:
        """Ignition level from OPERATION_CYCLE: the edges end and start operation cycles."""
        if on and not self.ignition_on:
            self.ignition_on = True
            self._start_cycle()
        elif not on and self.ignition_on:
            self._end_cycle()
            self.ignition_on = False

    def start_operation_cycle(self) -> None:
        """End the current cycle (if any) and start a new one."""
        if self.ignition_on:
            self._end_cycle()
        self.ignition_on = True
        self._start_cycle()

    def _start_cycle(self) -> None:
        for i in range(N_DTC):
            self.status_u8[i] = (self.status_u8[i] & ~TFTOC) | TNCTOC
            self.debounce_s16[i] = 0  # Dem: debounce restarts with the cycle

    def _end_cycle(self) -> None:
        kinds = self.config.kinds
        for i in range(N_DTC):
            st = self.status_u8[i]
            cyc = kinds[DTC_TABLE[i].kind].cycles
            if st & TFTOC:
                self.healing_cycles_u8[i] = 0
                self.aging_cycles_u8[i] = 0
            elif not st & TNCTOC:  # tested and passed, no failure this cycle
                st &= ~PDTC
                self.failed_cycles_u8[i] = 0  # confirmation needs consecutive failed cycles
                if st & WIR:
                    self.healing_cycles_u8[i] = _inc_u8(self.healing_cycles_u8[i])
                    if self.healing_cycles_u8[i] >= cyc.heal_cycles:
                        st &= ~WIR
                if st & CDTC:
                    self.aging_cycles_u8[i] = _inc_u8(self.aging_cycles_u8[i])
                    if self.aging_cycles_u8[i] >= cyc.age_cycles:
                        st &= ~(CDTC | WIR)
                        self.aging_cycles_u8[i] = 0
                        self.healing_cycles_u8[i] = 0
            # not tested this cycle: counters frozen
            self.status_u8[i] = st

    # -- monitor results --------------------------------------------------------------
    def damper_enabled(self, corner: int) -> bool:
        """Enable condition of a corner's damper test: its sensor tests are not failing (no
        testFailed, no failure this cycle, no pre-failed counter) and, if configured, have
        completed this cycle; its load test is not failing now (testFailed or pre-failed
        counter). A load estimate out of range is a condition of the moment (the estimate
        settling, a passenger getting out), not a suspect part: once it passes again the
        damper test resumes, where a sensor that failed once stays suspect all cycle."""
        need_complete = self.config.damper_requires_sensor_tests_complete
        for kind in SENSOR_KINDS:
            i = int(kind) * N_CORNERS + corner
            st = self.status_u8[i]
            if st & (TF | TFTOC) or self.debounce_s16[i] > 0:
                return False
            if need_complete and st & TNCTOC:
                return False
        i = int(DtcKind.LOAD) * N_CORNERS + corner
        return not (self.status_u8[i] & TF or self.debounce_s16[i] > 0)

    def step(
        self,
        damper: Sequence[int],
        sensors: Sequence[Sequence[int]],
        load: Sequence[int],
        ride_height: Sequence[int] = (0, 0, 0, 0),
    ) -> None:
        """One tick of results: ``damper[c]``, ``load[c]`` and ``ride_height[c]`` per
        corner, ``sensors[c]`` a tuple in ``SENSOR_KINDS`` order. Sensors, load and ride
        height are applied first, then each damper result, which is frozen (NOT_COMPLETE)
        while ``damper_enabled`` is false. A failing ride-height test does not inhibit the
        damper test: the estimator then goes on without that corner's ride heights."""
        if (len(damper) != N_CORNERS or len(sensors) != N_CORNERS or len(load) != N_CORNERS
                or len(ride_height) != N_CORNERS):
            raise ValueError("DtcManager.step needs one entry per corner (4)")
        for c in range(N_CORNERS):
            res = sensors[c]
            for k, kind in enumerate(SENSOR_KINDS):
                r = res[k]
                if r:
                    self.report(int(kind) * N_CORNERS + c, r)
            if load[c]:
                self.report(int(DtcKind.LOAD) * N_CORNERS + c, load[c])
            if ride_height[c]:
                self.report(int(DtcKind.RIDE_HEIGHT) * N_CORNERS + c, ride_height[c])
        for c in range(N_CORNERS):
            if damper[c] and self.damper_enabled(c):
                self.report(c, damper[c])

    def report(self, index: int, result: int) -> None:
        """Apply one monitor result to DTC ``index`` (no enable-condition check)."""
        if result == Report.NOT_COMPLETE or not self.ignition_on or not self.dtc_setting_on:
            return  # freeze: the counter and status stay as they are
        deb = self.config.kinds[DTC_TABLE[index].kind].debounce
        cnt = self.debounce_s16[index]
        if ((result == Report.PASSED or result == Report.PREPASSED)
                and cnt == deb.pass_threshold
                and not self.status_u8[index] & (TF | TNCTOC | TNCSLC)):
            return  # passed and qualified already: the report changes nothing
        if result == Report.PREFAILED:
            if deb.jump_up and cnt < deb.jump_up_value:
                cnt = deb.jump_up_value
            cnt = ssat(cnt + deb.inc_step, 16)
            if cnt > deb.fail_threshold:
                cnt = deb.fail_threshold
        elif result == Report.PREPASSED:
            if deb.jump_down and cnt > deb.jump_down_value:
                cnt = deb.jump_down_value
            cnt = ssat(cnt - deb.dec_step, 16)
            if cnt < deb.pass_threshold:
                cnt = deb.pass_threshold
        elif result == Report.FAILED:
            cnt = deb.fail_threshold
        elif result == Report.PASSED:
            cnt = deb.pass_threshold
        else:
            raise ValueError(f"unknown monitor result {result!r}")
        self.debounce_s16[index] = cnt
        if cnt >= deb.fail_threshold:
            self._qualified_failed(index)
        elif cnt <= deb.pass_threshold:
            self.status_u8[index] &= ~(TF | TNCTOC | TNCSLC)

    def _qualified_failed(self, i: int) -> None:
        st = self.status_u8[i]
        cyc = self.config.kinds[DTC_TABLE[i].kind].cycles
        if not st & TFTOC:  # first failure in this operation cycle
            self.failed_cycles_u8[i] = _inc_u8(self.failed_cycles_u8[i])
        if not st & TF and not self.tf_rose[i]:
            self.tf_rose[i] = True
            self.n_tf_rose_u8 += 1  # at most N_DTC (44)
        st = (st | TF | TFTOC | PDTC | TFSLC) & ~(TNCTOC | TNCSLC)
        if self.failed_cycles_u8[i] >= cyc.confirm_cycles:
            st |= CDTC
            if cyc.warning_indicator:
                st |= WIR
        self.healing_cycles_u8[i] = 0
        self.aging_cycles_u8[i] = 0
        self.status_u8[i] = st

    def take_tf_rises(self) -> list[int]:
        """The DTC indices whose testFailed rose since the last call, in table order; resets
        them."""
        if not self.n_tf_rose_u8:
            return []
        out = [i for i in range(N_DTC) if self.tf_rose[i]]
        for i in out:
            self.tf_rose[i] = False
        self.n_tf_rose_u8 = 0
        return out

    # -- diagnostics services ---------------------------------------------------------
    def clear(self, index: int | None = None) -> None:
        """ClearDiagnosticInformation: every DTC (index None: all groups) or the one DTC
        ``index``; status 0x50, every counter zero."""
        for i in range(N_DTC) if index is None else (index,):
            self.status_u8[i] = STATUS_CLEARED
            self.debounce_s16[i] = 0
            self.failed_cycles_u8[i] = 0
            self.healing_cycles_u8[i] = 0
            self.aging_cycles_u8[i] = 0
            if self.tf_rose[i]:
                self.tf_rose[i] = False
                self.n_tf_rose_u8 -= 1

    def status_bytes(self) -> tuple[int, ...]:
        return tuple(self.status_u8)

    def amber_lamp(self) -> bool:
        """Any DTC requesting the warning indicator."""
        for st in self.status_u8:
            if st & WIR:
                return True
        return False

    def status_of(self, kind: DtcKind, corner: int) -> int:
        return self.status_u8[dtc_index(kind, corner)]

    # -- persistence ------------------------------------------------------------------
    def snapshot(self) -> tuple[int, ...]:
        """Ints to persist: (version, N_DTC, ignition, then per DTC status, debounce
        counter, failed, healing and aging cycle counters)."""
        out = [SNAPSHOT_VERSION, N_DTC, 1 if self.ignition_on else 0]
        for i in range(N_DTC):
            out += [
                self.status_u8[i],
                self.debounce_s16[i],
                self.failed_cycles_u8[i],
                self.healing_cycles_u8[i],
                self.aging_cycles_u8[i],
            ]
        return tuple(out)

    def _restore(self, snap: Sequence[int]) -> None:
        if len(snap) != SNAPSHOT_WORDS:
            raise ValueError(
                f"DTC snapshot has {len(snap)} words, expected {SNAPSHOT_WORDS}"
            )
        if snap[0] != SNAPSHOT_VERSION or snap[1] != N_DTC:
            raise ValueError(f"DTC snapshot version/size {snap[0]}/{snap[1]} not supported")
        if snap[2] not in (0, 1):
            raise ValueError(f"DTC snapshot ignition flag must be 0 or 1, got {snap[2]}")
        for i in range(N_DTC):
            base = _HEADER_WORDS + _WORDS_PER_DTC * i
            st, cnt, fc, hc, ac = snap[base : base + _WORDS_PER_DTC]
            deb = self.config.kinds[DTC_TABLE[i].kind].debounce
            for name, v, lo, hi in (
                ("status", st, 0, U8_MAX),
                ("debounce counter", cnt, deb.pass_threshold, deb.fail_threshold),
                ("failed cycles", fc, 0, U8_MAX),
                ("healing cycles", hc, 0, U8_MAX),
                ("aging cycles", ac, 0, U8_MAX),
            ):
                if not isinstance(v, int) or isinstance(v, bool) or not lo <= v <= hi:
                    raise ValueError(f"DTC snapshot entry {i} {name} {v!r} out of range")
            self.status_u8[i] = st
            self.debounce_s16[i] = cnt
            self.failed_cycles_u8[i] = fc
            self.healing_cycles_u8[i] = hc
            self.aging_cycles_u8[i] = ac
        self.ignition_on = snap[2] == 1


def _inc_u8(v: int) -> int:
    return v + 1 if v < U8_MAX else U8_MAX
