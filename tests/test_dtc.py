"""ecu.core.dtc: J2012 codes, Dem counter debouncing, ISO 14229-1 status-bit transitions over
operation cycles (hand-worked from ISO 14229-1 Annex D), inhibition, snapshot."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ecu.core import dtc as d
from ecu.core.dtc import (
    CDTC,
    PDTC,
    TF,
    TFSLC,
    TFTOC,
    TNCSLC,
    TNCTOC,
    WIR,
    CycleParams,
    DebounceParams,
    DtcConfig,
    DtcKind,
    DtcManager,
    KindParams,
    Report,
)
from tools.dashboard.dtc import dtc_text

NC, PP, PF, P, F = (int(r) for r in Report)
ALL_NC = (NC,) * 4
SENS_NC = ((NC,) * 8,) * 4
SENS_OK = ((P,) * 8,) * 4  # every sensor test qualified passed


def _sensors_with(corner: int, kind: DtcKind, result: int) -> tuple[tuple[int, ...], ...]:
    rows = [list(r) for r in SENS_OK]
    rows[corner][d.SENSOR_KINDS.index(kind)] = result
    return tuple(tuple(r) for r in rows)


def _damper(corner: int, result: int) -> tuple[int, ...]:
    out = [NC] * 4
    out[corner] = result
    return tuple(out)


def test_status_bit_values_are_iso_14229_1() -> None:
    assert (TF, TFTOC, PDTC, CDTC, TNCSLC, TFSLC, TNCTOC, WIR) == (
        0x01, 0x02, 0x04, 0x08, 0x10, 0x20, 0x40, 0x80,
    )
    assert d.STATUS_CLEARED == 0x50


def test_dtc_codes_in_j2012_text() -> None:
    # Bit layout by hand: C = 01, 1 = 01, A = 1010 -> 0x5A; then 0x00..0x43; then the FTB.
    assert d.dtc_code(DtcKind.DAMPER, 0) == 0x5A0092
    assert d.dtc_code(DtcKind.WHEEL_LEVEL, 3) == 0x5A3328
    texts = [dtc_text(c) for c in d.DTC_CODES]  # the dashboard's independent decoder
    assert texts[:4] == ["C1A00-92", "C1A01-92", "C1A02-92", "C1A03-92"]
    assert dtc_text(d.DTC_CODES[d.dtc_index(DtcKind.FRAME_LOST, 1)]) == "C1A11-87"
    assert dtc_text(d.DTC_CODES[d.dtc_index(DtcKind.BODY_STUCK, 2)]) == "C1A22-2A"
    assert dtc_text(d.DTC_CODES[d.dtc_index(DtcKind.LOAD, 0)]) == "C1A40-64"
    assert dtc_text(d.DTC_CODES[d.dtc_index(DtcKind.RIDE_HEIGHT, 3)]) == "C1A53-64"
    assert len(set(d.DTC_CODES)) == d.N_DTC == 44
    assert all(t.startswith("C1") for t in texts)  # manufacturer-controlled chassis range


def test_fresh_memory_is_cleared_and_lamp_off() -> None:
    m = DtcManager()
    assert m.status_bytes() == (0x50,) * d.N_DTC
    assert not m.amber_lamp()


def test_counter_debounce_thresholds_jump_down_and_freeze() -> None:
    m = DtcManager()
    i = d.dtc_index(DtcKind.FRAME_LOST, 0)  # inc 1, dec 1, thresholds +-20, jump-down to 0
    for _ in range(19):
        m.report(i, PF)
    assert m.debounce_s16[i] == 19 and not m.status_u8[i] & TF
    for _ in range(50):
        m.report(i, NC)  # freeze: no change
    assert m.debounce_s16[i] == 19
    m.report(i, PF)
    assert m.debounce_s16[i] == 20 and m.status_u8[i] & TF
    m.report(i, PF)
    assert m.debounce_s16[i] == 20  # clamped at the threshold
    m.report(i, PP)
    assert m.debounce_s16[i] == -1  # jump down to 0, then one step
    assert m.status_u8[i] & TF  # not yet qualified passed
    for _ in range(19):
        m.report(i, PP)
    assert m.debounce_s16[i] == -20 and not m.status_u8[i] & TF
    m.report(i, F)  # qualified FAILED jumps straight to the threshold
    assert m.debounce_s16[i] == 20 and m.status_u8[i] & TF


def test_debounce_without_jump_and_step_sizes() -> None:
    m = DtcManager()
    i = d.dtc_index(DtcKind.BODY_SATURATED, 1)  # inc 4, dec 1, +200 / -200, no jump
    for _ in range(10):
        m.report(i, PF)
    assert m.debounce_s16[i] == 40
    for _ in range(10):
        m.report(i, PP)
    assert m.debounce_s16[i] == 30
    # 20 % saturated duty: +4 -1 -1 -1 -1 per 5 ticks = 0 net -> never qualifies
    for _ in range(1000):
        m.report(i, PF)
        for _ in range(4):
            m.report(i, PP)
    assert not m.status_u8[i] & TF
    m.report(i, P)
    assert m.debounce_s16[i] == -200


def _cfg(confirm: int = 1, heal: int = 3, age: int = 5) -> DtcConfig:
    base = d.default_config()
    kinds = list(base.kinds)
    kinds[DtcKind.DAMPER] = KindParams(DebounceParams(1, 1, 1, -1), CycleParams(confirm, heal, age))
    return DtcConfig(kinds=tuple(kinds))


def _drive_cycle(m: DtcManager, damper_result: int, corner: int = 0) -> None:
    """One operation cycle: sensors pass, the damper test reports once."""
    m.step(ALL_NC, SENS_OK, (P,) * 4)
    m.step(_damper(corner, damper_result), SENS_OK, (P,) * 4)


def test_status_timeline_confirm_heal_age() -> None:
    """Hand-worked against ISO 14229-1 Annex D (confirm 1, heal 3, age 5 cycles)."""
    m = DtcManager(_cfg(confirm=1, heal=3, age=5))
    i = 0
    assert m.status_u8[i] == 0x50  # TNCTOC | TNCSLC
    m.step(_damper(0, F), SENS_OK, (P,) * 4)  # enabled: sensors completed this tick
    assert m.status_u8[i] == TF | TFTOC | PDTC | CDTC | TFSLC | WIR == 0xAF
    assert m.amber_lamp()
    m.start_operation_cycle()  # cycle 2 begins: TFTOC cleared, TNCTOC set, TF kept
    assert m.status_u8[i] == 0xED
    _drive_cycle(m, P)
    assert m.status_u8[i] == 0xAC  # passed: TF and TNCTOC off
    m.start_operation_cycle()  # passed cycle ends: pending cleared, healing 1
    assert m.status_u8[i] == CDTC | TFSLC | WIR | TNCTOC == 0xE8
    assert m.healing_cycles_u8[i] == 1 and m.aging_cycles_u8[i] == 1
    m.start_operation_cycle()  # a cycle without any test result: counters frozen
    assert m.healing_cycles_u8[i] == 1 and m.status_u8[i] == 0xE8
    for _ in range(2):
        _drive_cycle(m, P)
        m.start_operation_cycle()
    assert m.healing_cycles_u8[i] == 3
    assert m.status_u8[i] == CDTC | TFSLC | TNCTOC == 0x68  # healed: lamp off, still confirmed
    assert not m.amber_lamp()
    for _ in range(2):
        _drive_cycle(m, P)
        m.start_operation_cycle()
    assert m.status_u8[i] == TFSLC | TNCTOC == 0x60  # aged after 5 passed cycles
    assert m.aging_cycles_u8[i] == 0


def test_failure_during_healing_restarts_counters() -> None:
    m = DtcManager(_cfg(confirm=1, heal=3, age=5))
    _drive_cycle(m, F)
    m.start_operation_cycle()
    _drive_cycle(m, P)
    m.start_operation_cycle()
    assert m.healing_cycles_u8[0] == 1
    _drive_cycle(m, F)
    assert m.healing_cycles_u8[0] == 0 and m.aging_cycles_u8[0] == 0
    assert m.status_u8[0] & WIR


def test_confirmation_after_two_consecutive_failed_cycles() -> None:
    m = DtcManager(_cfg(confirm=2))
    _drive_cycle(m, F)
    assert m.status_u8[0] == TF | TFTOC | PDTC | TFSLC  # pending only, no lamp
    assert not m.amber_lamp()
    m.start_operation_cycle()
    _drive_cycle(m, P)  # a passed cycle in between: pending cleared, count restarts
    m.start_operation_cycle()
    assert not m.status_u8[0] & PDTC and m.failed_cycles_u8[0] == 0
    _drive_cycle(m, F)
    m.start_operation_cycle()
    assert m.status_u8[0] & PDTC and not m.status_u8[0] & CDTC
    _drive_cycle(m, F)  # second consecutive failed cycle
    assert m.status_u8[0] & CDTC and m.status_u8[0] & WIR and m.amber_lamp()


def test_many_failures_in_one_cycle_count_one_cycle() -> None:
    m = DtcManager(_cfg(confirm=2))
    for _ in range(10):
        _drive_cycle(m, F)
    assert m.failed_cycles_u8[0] == 1 and not m.status_u8[0] & CDTC


def test_ignition_edges_end_and_start_cycles() -> None:
    m = DtcManager(_cfg(confirm=1))
    m.set_ignition(True)  # already on after power-up: no edge
    _drive_cycle(m, F)
    m.set_ignition(False)  # falling edge: cycle ends
    assert m.status_u8[0] & TFTOC  # TFTOC clears only when the next cycle starts
    m.step(_damper(0, P), SENS_OK, (P,) * 4)  # ignored outside a cycle
    assert m.status_u8[0] & TF
    m.set_ignition(True)  # rising edge: new cycle
    assert m.status_u8[0] & TNCTOC and not m.status_u8[0] & TFTOC
    m.set_ignition(True)
    _drive_cycle(m, P)
    assert not m.status_u8[0] & TF


def test_bad_sensor_inhibits_damper_test() -> None:
    m = DtcManager(_cfg(confirm=1))
    for kind in d.SENSOR_KINDS:
        m.clear()
        m.start_operation_cycle()
        sens = _sensors_with(0, kind, F)
        for _ in range(5):
            m.step(_damper(0, F), sens, (P,) * 4)
        assert m.status_of(kind, 0) & TF
        assert m.status_of(DtcKind.DAMPER, 0) == 0x50, kind  # frozen: never a service damper
        assert not m.damper_enabled(0) and m.damper_enabled(1)
    # load implausible also inhibits
    m.clear()
    m.start_operation_cycle()
    m.step(_damper(2, F), SENS_OK, (P, P, F, P))
    assert m.status_of(DtcKind.DAMPER, 2) == 0x50


def test_prefailing_or_incomplete_sensor_inhibits() -> None:
    m = DtcManager(_cfg(confirm=1))
    sens = _sensors_with(0, DtcKind.BODY_STUCK, PF)  # counter > 0 but not yet qualified
    m.step(_damper(0, F), sens, (P,) * 4)
    assert m.status_of(DtcKind.DAMPER, 0) == 0x50
    m.start_operation_cycle()
    m.step(_damper(0, F), SENS_NC, (P,) * 4)  # sensor tests not complete this cycle
    assert m.status_of(DtcKind.DAMPER, 0) == 0x50
    m.step(_damper(0, F), SENS_OK, (P,) * 4)
    assert m.status_of(DtcKind.DAMPER, 0) & TF


def test_sensor_failure_earlier_in_cycle_keeps_damper_inhibited() -> None:
    m = DtcManager(_cfg(confirm=1))
    m.step(ALL_NC, _sensors_with(0, DtcKind.WHEEL_SATURATED, F), (P,) * 4)
    m.step(_damper(0, F), SENS_OK, (P,) * 4)  # sensor recovered, but TFTOC this cycle
    assert m.status_of(DtcKind.DAMPER, 0) == 0x50


def test_clear_resets_everything() -> None:
    m = DtcManager(_cfg(confirm=1))
    _drive_cycle(m, F)
    m.step(ALL_NC, _sensors_with(1, DtcKind.FRAME_LOST, F), (P,) * 4)
    m.clear()
    assert m.status_bytes() == (0x50,) * d.N_DTC
    assert not any(m.debounce_s16) and not any(m.failed_cycles_u8)
    assert not m.amber_lamp()


def test_snapshot_round_trip_and_power_cycle() -> None:
    m = DtcManager(_cfg(confirm=1))
    _drive_cycle(m, F)
    m.step(ALL_NC, _sensors_with(3, DtcKind.BODY_LEVEL, PF), (P,) * 4)
    snap = m.snapshot()
    assert all(isinstance(v, int) for v in snap)
    assert len(snap) == 3 + 5 * d.N_DTC
    r = DtcManager(_cfg(confirm=1), snapshot=snap)  # power-up: stored cycle ends, new begins
    assert r.status_u8[0] == 0xED  # as after start_operation_cycle
    m.start_operation_cycle()
    assert r.snapshot() == m.snapshot()
    # ignition was off when saved: no second end-of-cycle
    m.set_ignition(False)
    r2 = DtcManager(_cfg(confirm=1), snapshot=m.snapshot())
    m.set_ignition(True)
    assert r2.snapshot() == m.snapshot()


@pytest.mark.parametrize(
    "mutate, match",
    [
        (lambda s: s[:-1], "words"),
        (lambda s: [2] + s[1:], "version"),
        (lambda s: s[:2] + [7] + s[3:], "ignition"),
        (lambda s: s[:3] + [256] + s[4:], "status"),
        (lambda s: s[:4] + [999] + s[5:], "debounce"),
        (lambda s: s[:5] + [-1] + s[6:], "failed cycles"),
    ],
)
def test_snapshot_validation(mutate, match) -> None:  # type: ignore[no-untyped-def]
    snap = list(DtcManager().snapshot())
    with pytest.raises(ValueError, match=match):
        DtcManager(snapshot=mutate(snap))


def test_parameter_validation() -> None:
    with pytest.raises(ValueError):
        DebounceParams(inc_step=0)
    with pytest.raises(ValueError):
        DebounceParams(fail_threshold=0)
    with pytest.raises(ValueError):
        DebounceParams(pass_threshold=0)
    with pytest.raises(ValueError):
        DebounceParams(fail_threshold=5, jump_down_value=5)
    with pytest.raises(ValueError):
        CycleParams(heal_cycles=5, age_cycles=3)
    with pytest.raises(ValueError):
        CycleParams(confirm_cycles=256)
    with pytest.raises(ValueError):
        DtcConfig(kinds=())
    with pytest.raises(ValueError):
        DtcManager().step(ALL_NC[:3], SENS_OK, (P,) * 4)
    with pytest.raises(ValueError):
        DtcManager().report(0, 9)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(st.integers(0, 5), st.integers(0, d.N_DTC - 1), st.integers(0, 4)),
        max_size=300,
    )
)
def test_status_invariants_hold_under_random_events(events: list[tuple[int, int, int]]) -> None:
    """ISO 14229-1 consistency: WIR -> CDTC; CDTC or PDTC -> TFSLC; TFTOC -> not TNCTOC;
    TFSLC -> not TNCSLC; counters stay within thresholds and 0..255."""
    m = DtcManager(_cfg(confirm=2, heal=2, age=3))
    for action, index, result in events:
        if action == 0:
            m.start_operation_cycle()
        elif action == 1:
            m.set_ignition(index % 2 == 0)
        else:
            m.report(index, result)
        for i, s in enumerate(m.status_u8):
            deb = m.config.kinds[d.DTC_TABLE[i].kind].debounce
            assert 0 <= s <= 0xFF
            assert not (s & WIR) or s & CDTC
            assert not (s & (CDTC | PDTC)) or s & TFSLC
            assert not (s & TFTOC) or not s & TNCTOC
            assert not (s & TFSLC) or not s & TNCSLC
            assert deb.pass_threshold <= m.debounce_s16[i] <= deb.fail_threshold
            assert 0 <= m.failed_cycles_u8[i] <= 255
    assert DtcManager(_cfg(confirm=2, heal=2, age=3), snapshot=m.snapshot()) is not None


def test_documented_timeline_with_default_parameters() -> None:
    """The example table of docs/dtc.md, with default_config()."""
    m = DtcManager()
    rows = []

    def row() -> None:
        rows.append((m.status_u8[0], m.debounce_s16[0], m.failed_cycles_u8[0],
                     m.healing_cycles_u8[0], m.aging_cycles_u8[0], int(m.amber_lamp())))

    row()
    m.step(ALL_NC, SENS_OK, (P,) * 4)
    row()
    for _ in range(3):
        m.step(_damper(0, PF), SENS_OK, (P,) * 4)
        row()
    m.set_ignition(False)
    row()
    m.set_ignition(True)
    row()
    m.step(ALL_NC, SENS_OK, (P,) * 4)
    for _ in range(3):
        m.step(_damper(0, PP), SENS_OK, (P,) * 4)
    row()
    m.set_ignition(False)
    row()
    for _ in range(2):
        m.set_ignition(True)
        m.step(_damper(0, P), SENS_OK, (P,) * 4)
        m.set_ignition(False)
        row()
    for _ in range(37):
        m.set_ignition(True)
        m.step(_damper(0, P), SENS_OK, (P,) * 4)
        m.set_ignition(False)
    row()
    m.clear()
    row()
    assert rows == [
        (0x50, 0, 0, 0, 0, 0),
        (0x50, 0, 0, 0, 0, 0),
        (0x50, 1, 0, 0, 0, 0),
        (0x50, 2, 0, 0, 0, 0),
        (0xAF, 3, 1, 0, 0, 1),
        (0xAF, 3, 1, 0, 0, 1),
        (0xED, 0, 1, 0, 0, 1),
        (0xAC, -3, 1, 0, 0, 1),
        (0xA8, -3, 0, 1, 1, 1),
        (0xA8, -3, 0, 2, 2, 1),
        (0x28, -3, 0, 3, 3, 0),
        (0x20, -3, 0, 0, 0, 0),
        (0x50, 0, 0, 0, 0, 0),
    ]


def test_load_out_of_range_inhibits_only_while_failing() -> None:
    """A load estimate out of range (settling, a passenger getting out) stops the damper
    test while it fails; once it passes again the test resumes in the same cycle, unlike a
    sensor fault, which keeps the corner's damper test inhibited all cycle."""
    m = DtcManager(_cfg(confirm=1))
    m.start_operation_cycle()
    for _ in range(3):
        m.step(_damper(2, F), SENS_OK, (P, P, F, P))
    assert m.status_of(DtcKind.LOAD, 2) & TF
    assert m.status_of(DtcKind.DAMPER, 2) == 0x50 and not m.damper_enabled(2)
    m.step(ALL_NC, SENS_OK, (P, P, P, P))  # jump down: passes at once
    assert not m.status_of(DtcKind.LOAD, 2) & TF and m.damper_enabled(2)
    for _ in range(5):
        m.step(_damper(2, F), SENS_OK, (P,) * 4)
    assert m.status_of(DtcKind.DAMPER, 2) & TF


def test_load_dtc_is_stored_without_the_amber_lamp() -> None:
    """A car loaded beyond the calibrated range (a heavy corner on its bumpstop) gets no
    damper verdict and a confirmed load DTC for the workshop, but no warning lamp for the
    driver; a failed sensor test lights it (the damper monitor is then unavailable)."""
    m = DtcManager()
    m.start_operation_cycle()
    for _ in range(3):
        m.step(ALL_NC, SENS_OK, (F, F, P, P))
    assert m.status_of(DtcKind.LOAD, 0) & CDTC and m.status_of(DtcKind.LOAD, 1) & CDTC
    assert not m.status_of(DtcKind.LOAD, 0) & WIR and not m.amber_lamp()
    for _ in range(300):
        m.step(ALL_NC, _sensors_with(2, DtcKind.WHEEL_LEVEL, F), (F, F, P, P))
    assert m.status_of(DtcKind.WHEEL_LEVEL, 2) & (CDTC | WIR) == CDTC | WIR
    assert m.amber_lamp()


def test_load_dtc_needs_30_bad_windows_in_a_row_but_inhibits_at_once() -> None:
    """The estimator reports the load once a window (PREFAILED out of range, PREPASSED in):
    a load that stays out of range for 30 windows is stored; a shorter excursion (the
    estimate settling, a stiffened stretch) is not, yet blocks the damper test while it
    lasts."""
    m = DtcManager()
    m.start_operation_cycle()
    sens_ok = SENS_OK
    for _ in range(29):
        m.step(ALL_NC, sens_ok, (PF, PP, PP, PP))
        assert not m.damper_enabled(0) and m.damper_enabled(1)
    assert not m.status_of(DtcKind.LOAD, 0) & (TF | CDTC)
    m.step(ALL_NC, sens_ok, (PP, PP, PP, PP))  # back in range: the count jumps down
    assert m.damper_enabled(0)
    for _ in range(29):
        m.step(ALL_NC, sens_ok, (PF, PP, PP, PP))
    assert not m.status_of(DtcKind.LOAD, 0) & TF  # 58 bad windows, never 30 in a row
    m = DtcManager()
    m.start_operation_cycle()
    for _ in range(30):
        m.step(ALL_NC, sens_ok, (PF, PP, PP, PP))
    assert m.status_of(DtcKind.LOAD, 0) & (TF | CDTC) == TF | CDTC and not m.amber_lamp()
