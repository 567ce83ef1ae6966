"""The dashboard listener behind a python-can Notifier on a virtual bus, in one process."""

from __future__ import annotations

import time
import uuid

import can

from tests.dashboard_frames import corrupted, damper_status, dtc_report
from tools.dashboard.listener import DashboardListener
from tools.dashboard.model import DashboardModel


def _wait_for(predicate, timeout_s: float = 3.0) -> bool:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.01)
    return predicate()


def test_listener_on_virtual_bus_and_bus_lost() -> None:
    channel = f"dash-{uuid.uuid4().hex}"
    rx = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    tx = can.Bus(interface="virtual", channel=channel)
    model = DashboardModel()
    events: list = []
    listener = DashboardListener(model, on_events=events.extend)
    notifier = can.Notifier(rx, [listener], timeout=0.05)
    try:
        tx.send(damper_status("FL", "OK", 1 << 15, 0))
        tx.send(damper_status("RR", "WORN", 19661, 0))  # 19661 / 2^15 = 60.0 %
        tx.send(dtc_report(1, 0x5A0064, 0xAF, 0))
        tx.send(corrupted(damper_status("FR", "OK", 1 << 15, 0)))
        tx.send(can.Message(arbitration_id=0x7DF, is_extended_id=False, data=bytes(8)))
        tx.send(can.Message(arbitration_id=0x555, is_extended_id=False, data=bytes(8)))
        assert _wait_for(lambda: model.frames_total == 6)
        with listener.lock:
            assert model.corners["RR"].state == "WORN"  # type: ignore[union-attr]
            assert round(model.corners["RR"].health_pct, 1) == 60.0  # type: ignore[union-attr]
            assert model.amber_lamp is True
            assert model.e2e_errors == {"DAMPER_STATUS_FR": 1}
            assert model.unknown_frames == 1  # 0x555
            assert model.diagnostic_frames == 1  # 0x7DF: a functional UDS request
            assert model.stats().frames_per_s == 6.0
        assert not listener.lost.is_set()
        rx.shutdown()  # the bus goes away under the Notifier
        assert _wait_for(listener.lost.is_set)
        assert model.bus_lost is not None and "closed" in model.bus_lost.lower()
        assert events[-1].kind == "bus_lost"
        assert sum(e.kind == "bus_lost" for e in events) == 1  # reported once
    finally:
        notifier.stop()
        rx.shutdown()
        tx.shutdown()
