"""python-can Listener that decodes Shockbench frames with cantools and feeds a DashboardModel."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any, cast

import can
import cantools
from cantools.database.can import Database
from cantools.database.can import Message as DbcMessage

from dbc import CORNERS, e2e, load_database
from ecu.uds_transport import DIAGNOSTIC_IDS
from tools.dashboard.busload import frame_bits
from tools.dashboard.model import (
    BusLost,
    DamperStatus,
    DashboardModel,
    DiagnosticFrame,
    DtcReport,
    E2eError,
    Event,
    Frame,
    UnknownFrame,
)

_DAMPER_STATUS = {f"DAMPER_STATUS_{corner}": corner for corner in CORNERS}


class DashboardListener(can.Listener):
    """Decodes each received frame and feeds `model` under `lock`; events go to `on_events`.

    E2E profile 2 is checked per message with `dbc.e2e.E2EReceiver` (every lost frame counts):
    a CRC error or a repeated counter discards the frame's data; a counter jump is counted as
    an error but its (CRC-valid) data is still shown. `clock` stamps arrival (one time base
    for all buses, whatever their hardware timestamps).
    """

    def __init__(
        self,
        model: DashboardModel,
        on_events: Callable[[list[Event]], None] | None = None,
        db: Database | None = None,
        clock: Callable[[], float] = time.time,
    ) -> None:
        self.model = model
        self.on_events = on_events
        self.db = db if db is not None else load_database()
        self.clock = clock
        self.lock = threading.Lock()
        self.lost = threading.Event()
        self._receivers: dict[str, e2e.E2EReceiver] = {}

    def on_message_received(self, msg: can.Message) -> None:
        frame = self.decode(msg)
        self._feed(frame, frame_bits(msg))

    def on_error(self, exc: Exception) -> None:
        """The Notifier's receive thread died: the bus is gone."""
        self._feed(BusLost(f"{type(exc).__name__}: {exc}"), 0)

    def bus_lost(self, reason: str) -> None:
        self._feed(BusLost(reason), 0)

    def _feed(self, frame: Frame, bits: int) -> None:
        with self.lock:
            events = self.model.feed(self.clock(), frame, bits)
        if isinstance(frame, BusLost):
            self.lost.set()
        if events and self.on_events is not None:
            self.on_events(events)

    def decode(self, msg: can.Message) -> Frame:
        """What `msg` means to the dashboard (physical units); never raises on bad frames."""
        if msg.is_error_frame or msg.is_remote_frame:
            return UnknownFrame(msg.arbitration_id)
        try:
            dbc_msg = self.db.get_message_by_frame_id(msg.arbitration_id)
        except KeyError:
            if not msg.is_extended_id and msg.arbitration_id in DIAGNOSTIC_IDS:
                return DiagnosticFrame(msg.arbitration_id)
            return UnknownFrame(msg.arbitration_id)
        if msg.is_extended_id != dbc_msg.is_extended_frame:
            return UnknownFrame(msg.arbitration_id)
        data = bytes(msg.data)
        if len(data) != dbc_msg.length:
            return E2eError(dbc_msg.name, f"{len(data)} data bytes, DBC says {dbc_msg.length}")
        status = self._receiver(dbc_msg.name).check(data)
        if status is e2e.E2EStatus.ERROR:
            return E2eError(dbc_msg.name, f"CRC mismatch (counter {e2e.counter_of(data)})")
        if status is e2e.E2EStatus.REPEATED:
            return E2eError(dbc_msg.name, f"counter {e2e.counter_of(data)} repeated")
        shown = self._interpret(dbc_msg, data)
        if status is e2e.E2EStatus.WRONGSEQUENCE:
            accepted = shown if isinstance(shown, (DamperStatus, DtcReport)) else None
            return E2eError(dbc_msg.name, f"counter jumped to {e2e.counter_of(data)}", accepted)
        return shown

    def _receiver(self, name: str) -> e2e.E2EReceiver:
        receiver = self._receivers.get(name)
        if receiver is None:
            receiver = self._receivers[name] = e2e.E2EReceiver(name)
        return receiver

    def _interpret(self, dbc_msg: DbcMessage, data: bytes) -> Frame:
        corner = _DAMPER_STATUS.get(dbc_msg.name)
        if corner is None and dbc_msg.name != "DTC_REPORT":
            return None
        try:
            # not a container message, so decode gives one signal-name -> value mapping
            signals = cast(
                "dict[str, Any]", dbc_msg.decode(data, scaling=True, decode_choices=True)
            )
        except cantools.database.DecodeError as err:
            return E2eError(dbc_msg.name, f"cannot decode: {err}")
        if corner is not None:
            return DamperStatus(
                corner=corner,
                state=_choice_name(signals["STATE"], "STATE"),
                health=float(signals["HEALTH"]),
                confidence_pct=float(signals["CONFIDENCE"]),
                saturation_count=int(signals["SATURATION_COUNT"]),
                vrel_rms_mmps=float(signals["VREL_RMS"]),
            )
        return DtcReport(
            amber_lamp=_choice_name(signals["AMBER_LAMP"], "AMBER_LAMP") == "ON",
            dtc_index=int(signals["DTC_INDEX"]),
            dtc_code=int(signals["DTC_CODE"]),
            dtc_status=int(signals["DTC_STATUS"]),
            dtc_total=int(signals["DTC_TOTAL"]),
        )


def _choice_name(value: object, signal: str) -> str:
    """The value-table name cantools decoded, or SIGNAL_<n> for a value the table lacks."""
    if isinstance(value, (int, float)):
        return f"{signal}_{int(value)}"
    return str(value)
