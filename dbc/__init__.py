"""The CAN contract: the DBC file and its loader. Nobody hard-codes an id or a rate."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import cantools
from cantools.database.can import Database

DBC_PATH = Path(__file__).with_name("shockbench.dbc")

CORNERS: tuple[str, ...] = ("FL", "FR", "RL", "RR")


@lru_cache(maxsize=1)
def load_database() -> Database:
    """The project's DBC, loaded once (strict: overlapping signals are an error)."""
    db = cantools.database.load_file(str(DBC_PATH), strict=True)
    assert isinstance(db, Database)
    return db


def accel_message_name(corner: str) -> str:
    return f"ACCEL_{corner.upper()}"


def accel_sample_rate_hz() -> int:
    """Accelerometer sample rate on the bus, from the ACCEL frames' GenMsgCycleTime."""
    cycle_ms = load_database().get_message_by_name("ACCEL_FL").cycle_time
    assert cycle_ms and 1000 % cycle_ms == 0
    return 1000 // cycle_ms


# Accelerometer raw counts: +-16 g in int16, so 1 LSB = 1/2048 g (the DBC factor).
ACCEL_LSB_G = 1.0 / 2048.0
STANDARD_GRAVITY_MPS2 = 9.80665
ACCEL_LSB_MPS2 = ACCEL_LSB_G * STANDARD_GRAVITY_MPS2
