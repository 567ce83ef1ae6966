"""Frames for the dashboard tests, encoded with cantools from the project's DBC (E2E applied)."""

from __future__ import annotations

import can

from dbc import codec

HEALTH_RAW_PER_UNIT = 1 << 15  # Q1.15
STATE_RAW = {"INIT": 0, "LEARNING": 1, "OK": 2, "WORN": 3, "SENSOR_FAULT": 6}


def damper_status(
    corner: str,
    state: str,
    health_raw: int,
    counter: int,
    confidence_raw: int = 180,
    vrel_rms_raw: int = 64 * 40,
) -> can.Message:
    return codec.encode(
        f"DAMPER_STATUS_{corner}",
        {
            "STATE": STATE_RAW[state],
            "HEALTH": health_raw,
            "CONFIDENCE": confidence_raw,
            "SATURATION_COUNT": 0,
            "VREL_RMS": vrel_rms_raw,
        },
        counter,
    )


def dtc_report(
    lamp: int, code: int, status: int, counter: int, index: int = 0, total: int = 4
) -> can.Message:
    return codec.encode(
        "DTC_REPORT",
        {
            "AMBER_LAMP": lamp,
            "DTC_INDEX": index,
            "DTC_CODE": code,
            "DTC_STATUS": status,
            "DTC_TOTAL": total,
        },
        counter,
    )


def corrupted(msg: can.Message) -> can.Message:
    """The same frame with its E2E CRC byte flipped."""
    data = bytearray(msg.data)
    data[0] ^= 0xFF
    return can.Message(arbitration_id=msg.arbitration_id, is_extended_id=False, data=bytes(data))
