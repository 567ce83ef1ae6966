"""SAE J2012 DTC text and ISO 14229-1 status bits, against hand-worked examples."""

from __future__ import annotations

import pytest

from tools.dashboard.dtc import STATUS_BIT_NAMES, dtc_text, parse_dtc, status_bits


@pytest.mark.parametrize(
    ("code_raw", "text"),
    [
        # 0x5A = 01 01 1010: C, 1, A; middle 0x00; FTB 0x64 (signal plausibility failure)
        (0x5A0064, "C1A00-64"),
        # 0x04 = 00 00 0100: P, 0, 4; middle 0x20 -> P0420 (catalyst efficiency), FTB 0
        (0x042000, "P0420-00"),
        # 0xC1 = 11 00 0001: U, 0, 1; middle 0x55 -> U0155 (lost comm. with cluster)
        (0xC15587, "U0155-87"),
        # 0x92 = 10 01 0010: B, 1, 2; middle 0x34
        (0x923411, "B1234-11"),
        # 0x7F = 01 11 1111: C, 3, F
        (0x7FAB1C, "C3FAB-1C"),
        (0x000000, "P0000-00"),
        (0xFFFFFF, "U3FFF-FF"),
    ],
)
def test_dtc_text_hand_worked(code_raw: int, text: str) -> None:
    assert dtc_text(code_raw) == text
    assert parse_dtc(text) == code_raw and parse_dtc(text.lower()) == code_raw
    assert parse_dtc(f"{code_raw:#08x}") == code_raw


@pytest.mark.parametrize("bad", ["C1A00", "C1A0-92", "X1A00-92", "C4A00-92", "C1A00-9",
                                 "C1G00-92", "0x1000000", "0xZZ", ""])
def test_parse_dtc_names_what_is_wrong(bad: str) -> None:
    with pytest.raises(ValueError, match="DTC"):
        parse_dtc(bad)


@pytest.mark.parametrize("bad", [-1, 0x1000000])
def test_dtc_text_rejects_non_three_byte(bad: int) -> None:
    with pytest.raises(ValueError, match="3-byte"):
        dtc_text(bad)


def test_status_bits_iso14229_order() -> None:
    # 0x50 is the status after ClearDiagnosticInformation: bits 4 and 6
    assert status_bits(0x50) == (
        "testNotCompletedSinceLastClear",
        "testNotCompletedThisOperationCycle",
    )
    # 0x2F: failed now, this cycle, pending, confirmed, since last clear
    assert status_bits(0x2F) == (
        "testFailed",
        "testFailedThisOperationCycle",
        "pendingDTC",
        "confirmedDTC",
        "testFailedSinceLastClear",
    )
    assert status_bits(0x80) == ("warningIndicatorRequested",)
    assert status_bits(0x00) == ()
    assert status_bits(0xFF) == STATUS_BIT_NAMES
    for bit, name in enumerate(STATUS_BIT_NAMES):
        assert status_bits(1 << bit) == (name,)


def test_status_bits_rejects_non_byte() -> None:
    with pytest.raises(ValueError, match="one byte"):
        status_bits(0x100)
