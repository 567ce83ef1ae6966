"""DTC snapshot records (freeze frames): what the ECU saw when a DTC's test failed.

Per DTC two records (ISO 14229-1 DTCSnapshotRecordNumber): ``FIRST`` (0x01) holds the first
failure since the last clear and is never overwritten; ``LATEST`` (0x02) the most recent one.
Both are captured on the rising edge of testFailed (AUTOSAR Dem trigger "on test failed"),
with an occurrence counter (ISO 14229-1 Annex D: DTC occurrence counter). Records stay until
ClearDiagnosticInformation, like testFailedSinceLastClear; an aged DTC keeps them.

Memory is fixed: 44 DTCs x (1 + 2 records x 15 words); packed as a firmware would store it
(the word widths of `SnapshotRecord`), 44 x (1 + 2 x 28) = 2508 bytes of non-volatile memory.
"""

from __future__ import annotations

from collections.abc import Sequence

from ecu.core.fixmath import U8_MAX, U16_MAX, U32_MAX

FIRST = 0x01
LATEST = 0x02
RECORD_NUMBERS = (FIRST, LATEST)
FF_VERSION = 1
_HEADER_WORDS = 3  # version, number of DTCs, operation cycles since the clear
#: one record: (attribute, lowest, highest); the snapshot stores them in this order
RECORD_FIELDS: tuple[tuple[str, int, int], ...] = (
    ("cycle_u16", 0, U16_MAX),  # operation cycles since the last clear (0: the clear's own)
    ("tick_u32", 0, U32_MAX),  # core steps (5 ms ticks) before this one in that cycle
    ("speed_q9_7", -1, 0xFFFF),  # VEHICLE_SPEED raw (1/128 km/h); -1 unknown or stale
    ("state_u8", 0, U8_MAX),  # the corner's DAMPER_STATUS state
    ("health_u16", 0, U16_MAX),  # reported health, Q15 (1.0 = 32768), clipped
    ("confidence_u8", 0, U8_MAX),  # 0.5 % steps
    ("vrel_rms_u16", 0, U16_MAX),  # relative-velocity rms, 1/64 mm/s
    ("load_kg_u16", 0, U16_MAX),  # accelerometer load estimate, 0 before the first solve
    ("ride_load_kg_u16", 0, U16_MAX),  # ride-height load the references use, 0 unused
    ("near_stop_u16", 0, U16_MAX),  # near-bumpstop share of the time, Q15
    ("ride_trusted_u8", 0, 1),  # the ride-height monitor trusts the corner's sensor
    ("body_q4_11", -0x8000, 0x7FFF),  # the tick's body accelerometer counts
    ("wheel_q4_11", -0x8000, 0x7FFF),  # ... wheel accelerometer counts
    ("ride_s12", -0x800, 0x7FF),  # ... latest RIDE_HEIGHT raw (0.05 mm), 0 without
)
_RECORD_WORDS = 1 + len(RECORD_FIELDS)  # a present flag, then the fields


class SnapshotRecord:
    """One freeze frame of one DTC's corner (the fields of `RECORD_FIELDS`)."""

    __slots__ = tuple(name for name, _, _ in RECORD_FIELDS)
    cycle_u16: int
    tick_u32: int
    speed_q9_7: int
    state_u8: int
    health_u16: int
    confidence_u8: int
    vrel_rms_u16: int
    load_kg_u16: int
    ride_load_kg_u16: int
    near_stop_u16: int
    ride_trusted_u8: int
    body_q4_11: int
    wheel_q4_11: int
    ride_s12: int

    def __init__(self, words: Sequence[int]) -> None:
        if len(words) != len(RECORD_FIELDS):
            raise ValueError(f"a snapshot record has {len(RECORD_FIELDS)} words, "
                             f"got {len(words)}")
        for (name, lo, hi), v in zip(RECORD_FIELDS, words, strict=True):
            if not isinstance(v, int) or isinstance(v, bool) or not lo <= v <= hi:
                raise ValueError(f"snapshot record field {name} {v!r} outside {lo}..{hi}")
            setattr(self, name, v)

    def words(self) -> tuple[int, ...]:
        return tuple(getattr(self, name) for name, _, _ in RECORD_FIELDS)


class FreezeFrames:
    """The freeze-frame memory of ``n_dtc`` DTCs (index = the DTC table's index)."""

    __slots__ = ("n_dtc", "first", "latest", "occurrences_u8", "cycle_u16", "tick_u32")

    def __init__(self, n_dtc: int, snapshot: Sequence[int] | None = None) -> None:
        if n_dtc < 1:
            raise ValueError(f"FreezeFrames needs at least one DTC, got {n_dtc}")
        self.n_dtc = n_dtc
        self.first: list[SnapshotRecord | None] = [None] * n_dtc
        self.latest: list[SnapshotRecord | None] = [None] * n_dtc
        self.occurrences_u8 = [0] * n_dtc
        self.cycle_u16 = 0
        self.tick_u32 = 0
        if snapshot is not None:
            self._restore(snapshot)
            self.start_operation_cycle()  # power-up: the stored cycle ended with the power

    def start_operation_cycle(self) -> None:
        self.cycle_u16 = self.cycle_u16 + 1 if self.cycle_u16 < U16_MAX else U16_MAX
        self.tick_u32 = 0

    def tick(self) -> None:
        """The end of one core step (5 ms) of the current operation cycle (saturates after
        248 days)."""
        if self.tick_u32 < U32_MAX:
            self.tick_u32 += 1

    def capture(self, index: int, environment: Sequence[int]) -> None:
        """testFailed of DTC ``index`` rose: store ``environment`` (the `RECORD_FIELDS`
        after cycle and tick) as its latest record, and as its first if it has none."""
        record = SnapshotRecord((self.cycle_u16, self.tick_u32, *environment))
        if self.first[index] is None:
            self.first[index] = record
        self.latest[index] = record
        if self.occurrences_u8[index] < U8_MAX:
            self.occurrences_u8[index] += 1

    def clear(self, index: int | None = None) -> None:
        """ClearDiagnosticInformation: every DTC's records (index None) or one DTC's. Clearing
        every DTC restarts the cycle count (the current cycle is cycle 0 since the clear)."""
        indices = range(self.n_dtc) if index is None else (index,)
        for i in indices:
            self.first[i] = None
            self.latest[i] = None
            self.occurrences_u8[i] = 0
        if index is None:
            self.cycle_u16 = 0

    def record(self, index: int, number: int) -> SnapshotRecord | None:
        """DTC ``index``'s record ``number`` (FIRST or LATEST), None if not stored."""
        if number == FIRST:
            return self.first[index]
        if number == LATEST:
            return self.latest[index]
        raise ValueError(f"snapshot record number must be {FIRST} or {LATEST}, got {number}")

    # -- persistence ------------------------------------------------------------------
    def snapshot(self) -> tuple[int, ...]:
        """Ints to persist: (version, number of DTCs, cycles since the clear, then per DTC
        its occurrence counter and both records, each a present flag and its fields)."""
        out = [FF_VERSION, self.n_dtc, self.cycle_u16]
        empty = (0,) * len(RECORD_FIELDS)
        for i in range(self.n_dtc):
            out.append(self.occurrences_u8[i])
            for rec in (self.first[i], self.latest[i]):
                if rec is None:
                    out.append(0)
                    out.extend(empty)
                else:
                    out.append(1)
                    out.extend(rec.words())
        return tuple(out)

    @staticmethod
    def snapshot_words(n_dtc: int) -> int:
        return _HEADER_WORDS + n_dtc * (1 + 2 * _RECORD_WORDS)

    def _restore(self, snap: Sequence[int]) -> None:
        if len(snap) != self.snapshot_words(self.n_dtc):
            raise ValueError(f"freeze-frame snapshot has {len(snap)} words, expected "
                             f"{self.snapshot_words(self.n_dtc)}")
        if snap[0] != FF_VERSION or snap[1] != self.n_dtc:
            raise ValueError(f"freeze-frame snapshot version/size {snap[0]}/{snap[1]} "
                             f"not supported")
        cycle = snap[2]
        if not isinstance(cycle, int) or isinstance(cycle, bool) or not 0 <= cycle <= U16_MAX:
            raise ValueError(f"freeze-frame snapshot cycle count {cycle!r} out of range")
        pos = _HEADER_WORDS
        for i in range(self.n_dtc):
            occ = snap[pos]
            if not isinstance(occ, int) or isinstance(occ, bool) or not 0 <= occ <= U8_MAX:
                raise ValueError(f"freeze-frame entry {i} occurrence counter {occ!r} "
                                 f"out of range")
            records: list[SnapshotRecord | None] = []
            for k in range(2):
                base = pos + 1 + k * _RECORD_WORDS
                present = snap[base]
                if present not in (0, 1) or isinstance(present, bool):
                    raise ValueError(f"freeze-frame entry {i} record {k + 1} present flag "
                                     f"{present!r} is not 0 or 1")
                fields = snap[base + 1: base + _RECORD_WORDS]
                try:
                    records.append(SnapshotRecord(fields) if present else None)
                except ValueError as err:
                    raise ValueError(f"freeze-frame entry {i} record {k + 1}: {err}") from None
            if (records[0] is None) != (records[1] is None) or (records[0] is None) != (occ == 0):
                raise ValueError(f"freeze-frame entry {i}: records and occurrence counter "
                                 f"{occ} disagree")
            self.first[i], self.latest[i] = records
            self.occurrences_u8[i] = occ
            pos += 1 + 2 * _RECORD_WORDS
        self.cycle_u16 = cycle
