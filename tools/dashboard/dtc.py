"""ISO 14229-1 / SAE J2012 DTC text: the 3-byte code as "C1A00-64" and the status byte's bits."""

from __future__ import annotations

# SAE J2012 / ISO 15031-6: the top two bits of the high byte give the system letter.
_SYSTEM_LETTERS = "PCBU"

# ISO 14229-1 DTC status byte, bit 0 first (Table D.14 of ISO 14229-1:2013).
STATUS_BIT_NAMES: tuple[str, ...] = (
    "testFailed",
    "testFailedThisOperationCycle",
    "pendingDTC",
    "confirmedDTC",
    "testNotCompletedSinceLastClear",
    "testFailedSinceLastClear",
    "testNotCompletedThisOperationCycle",
    "warningIndicatorRequested",
)


def dtc_text(code_raw: int) -> str:
    """A 24-bit ISO 14229-1 DTC as SAE J2012 text plus failure-type byte, e.g. 0x5A0064 -> C1A00-64.

    High byte: bits 7-6 letter (P/C/B/U), bits 5-4 first digit (0-3), bits 3-0 second digit
    (hex); middle byte: third and fourth digits (hex); low byte: failure type (FTB).
    Raises ValueError outside 0..0xFFFFFF.
    """
    if not 0 <= code_raw <= 0xFFFFFF:
        raise ValueError(f"DTC code {code_raw:#x} is not a 3-byte value")
    high = (code_raw >> 16) & 0xFF
    middle = (code_raw >> 8) & 0xFF
    failure_type = code_raw & 0xFF
    letter = _SYSTEM_LETTERS[high >> 6]
    return f"{letter}{(high >> 4) & 0x3:d}{high & 0xF:X}{middle:02X}-{failure_type:02X}"


def parse_dtc(text: str) -> int:
    """The 3-byte DTC of ``dtc_text``'s form ("C1A00-92") or of a hex number ("0x5A0092");
    ValueError naming what is wrong otherwise."""
    t = text.strip()
    if t[:2].lower() == "0x":
        try:
            code = int(t, 16)
        except ValueError:
            raise ValueError(f"DTC {text!r}: not a hex number") from None
        if not 0 <= code <= 0xFFFFFF:
            raise ValueError(f"DTC {text!r} is not a 3-byte value")
        return code
    head, sep, ftb = t.upper().partition("-")
    digits = "0123456789ABCDEF"
    if (not sep or len(head) != 5 or head[0] not in _SYSTEM_LETTERS or head[1] not in "0123"
            or any(ch not in digits for ch in head[2:] + ftb) or len(ftb) != 2):
        raise ValueError(f"DTC {text!r}: expected a code like C1A00-92 or 0x5A0092")
    high = (_SYSTEM_LETTERS.index(head[0]) << 6) | (int(head[1]) << 4) | int(head[2], 16)
    return (high << 16) | (int(head[3:5], 16) << 8) | int(ftb, 16)


def status_bits(status_raw: int) -> tuple[str, ...]:
    """Names of the bits set in an ISO 14229-1 DTC status byte, bit 0 first."""
    if not 0 <= status_raw <= 0xFF:
        raise ValueError(f"DTC status {status_raw:#x} is not one byte")
    return tuple(name for bit, name in enumerate(STATUS_BIT_NAMES) if status_raw >> bit & 1)


# testFailed, testFailedThisOperationCycle, pendingDTC, confirmedDTC, testFailedSinceLastClear,
# warningIndicatorRequested: a DTC with any of these has failed and is worth showing; the
# rest (0x00 passed, 0x50 not yet tested) are counted, not listed.
FAILED_STATUS_MASK = 0x01 | 0x02 | 0x04 | 0x08 | 0x20 | 0x80


def has_failed(status_raw: int) -> bool:
    """True when the ISO 14229-1 status byte records a failure (see FAILED_STATUS_MASK)."""
    return bool(status_raw & FAILED_STATUS_MASK)
