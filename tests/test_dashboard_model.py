"""The dashboard model fed frames encoded with cantools from the DBC, through the listener's
decoder called directly (no bus, no threads)."""

from __future__ import annotations

import json

import can
import pytest

from tests.dashboard_frames import corrupted, damper_status, dtc_report
from tools.dashboard.listener import DashboardListener
from tools.dashboard.model import DamperStatus, DashboardModel


class StepClock:
    """Arrival times 0.0, 0.01, 0.02, ... (one per frame)."""

    def __init__(self, step_s: float = 0.01) -> None:
        self.t_s = -step_s
        self.step_s = step_s

    def __call__(self) -> float:
        self.t_s += self.step_s
        return self.t_s


def make() -> tuple[DashboardModel, DashboardListener, list]:
    model = DashboardModel()
    events: list = []
    listener = DashboardListener(model, on_events=events.extend, clock=StepClock())
    return model, listener, events


def test_damper_status_decoded_with_physical_scaling() -> None:
    model, listener, events = make()
    # HEALTH 26214 / 2^15 = 0.8 -> 80.0 %; CONFIDENCE 190 * 0.5 = 95 %; VREL 2560/64 = 40 mm/s
    listener.on_message_received(damper_status("RL", "WORN", 26214, 0, confidence_raw=190))
    status = model.corners["RL"]
    assert status is not None
    assert status.state == "WORN"
    assert status.health_pct == pytest.approx(80.0, abs=0.002)
    assert status.confidence_pct == 95.0
    assert status.vrel_rms_mmps == 40.0
    assert [e.text for e in events] == ["state RL - -> WORN", "health RL - -> 80.0%"]
    assert model.corners["FL"] is None


def test_health_events_only_beyond_one_point() -> None:
    model, listener, events = make()
    full = 1 << 15
    for counter, pct in enumerate([100.0, 99.5, 99.01, 98.9, 97.5, 97.0]):
        listener.on_message_received(damper_status("FL", "OK", round(full * pct / 100), counter))
    health = [e.text for e in events if e.kind == "health"]
    # reported value moves only when the change from the last report exceeds 1 point
    assert health == [
        "health FL - -> 100.0%",
        "health FL 100.0% -> 98.9%",
        "health FL 98.9% -> 97.5%",
    ]


def test_state_changes_from_value_table() -> None:
    model, listener, events = make()
    for counter, state in enumerate(["INIT", "LEARNING", "LEARNING", "OK", "WORN"]):
        listener.on_message_received(damper_status("FR", state, 1 << 15, counter))
    assert [e.text for e in events if e.kind == "state"] == [
        "state FR - -> INIT",
        "state FR INIT -> LEARNING",
        "state FR LEARNING -> OK",
        "state FR OK -> WORN",
    ]


def test_dtc_transitions_and_lamp() -> None:
    model, listener, events = make()
    listener.on_message_received(dtc_report(0, 0x5A0064, 0x50, 0))
    listener.on_message_received(dtc_report(0, 0x5A0064, 0x50, 1))  # unchanged: no event
    listener.on_message_received(dtc_report(0, 0x5A0064, 0x27, 2))
    listener.on_message_received(dtc_report(1, 0x5A0064, 0xAF, 3))
    listener.on_message_received(dtc_report(0, 0x5A0064, 0x28, 4))
    assert [e.text for e in events] == [
        "SERVICE DAMPER lamp OFF",
        "DTC C1A00-64 status 0x50 [testNotCompletedSinceLastClear, "
        "testNotCompletedThisOperationCycle]",
        "DTC C1A00-64 status 0x50 -> 0x27 +testFailed +testFailedThisOperationCycle "
        "+pendingDTC +testFailedSinceLastClear -testNotCompletedSinceLastClear "
        "-testNotCompletedThisOperationCycle",
        "SERVICE DAMPER lamp ON",
        "DTC C1A00-64 status 0x27 -> 0xAF +confirmedDTC +warningIndicatorRequested",
        "SERVICE DAMPER lamp OFF",
        "DTC C1A00-64 status 0xAF -> 0x28 -testFailed -testFailedThisOperationCycle "
        "-pendingDTC -warningIndicatorRequested",
    ]
    assert model.amber_lamp is False
    assert model.dtcs[0].status == 0x28 and model.dtc_total == 4


def test_e2e_errors_counted_per_message_and_bad_data_dropped() -> None:
    model, listener, events = make()
    listener.on_message_received(damper_status("FL", "OK", 1 << 15, 0))
    listener.on_message_received(corrupted(damper_status("FL", "WORN", 1000, 1)))  # CRC error
    assert model.corners["FL"].state == "OK"  # type: ignore[union-attr]
    listener.on_message_received(damper_status("FL", "OK", 1 << 15, 1))
    listener.on_message_received(damper_status("FL", "OK", 1 << 15, 1))  # repeated counter
    listener.on_message_received(damper_status("FL", "WORN", 1 << 14, 5))  # 3 frames lost
    # a counter jump is an error, but the CRC-valid data is still shown
    assert model.corners["FL"].state == "WORN"  # type: ignore[union-attr]
    listener.on_message_received(dtc_report(0, 0x5A0064, 0x50, 0))
    listener.on_message_received(corrupted(dtc_report(1, 0x5A0064, 0xAF, 1)))
    assert model.amber_lamp is False
    assert model.e2e_errors == {"DAMPER_STATUS_FL": 3, "DTC_REPORT": 1}
    e2e_texts = [e.text for e in events if e.kind == "e2e"]
    assert e2e_texts[0] == "E2E error DAMPER_STATUS_FL: CRC mismatch (counter 1)"
    assert e2e_texts[1] == "E2E error DAMPER_STATUS_FL: counter 1 repeated"
    assert e2e_texts[2] == "E2E error DAMPER_STATUS_FL: counter jumped to 5"
    assert model.frames_total == 7


def test_unknown_and_malformed_frames() -> None:
    model, listener, events = make()
    listener.on_message_received(
        can.Message(arbitration_id=0x555, is_extended_id=False, data=b"\x01")
    )
    listener.on_message_received(
        can.Message(arbitration_id=0x300, is_extended_id=True, data=bytes(8))
    )
    listener.on_message_received(
        can.Message(arbitration_id=0x300, is_extended_id=False, data=bytes(3))
    )
    assert model.unknown_frames == 2
    assert model.e2e_errors == {"DAMPER_STATUS_FL": 1}
    assert events[-1].text == "E2E error DAMPER_STATUS_FL: 3 data bytes, DBC says 8"


def test_bus_statistics_window_and_summary() -> None:
    model = DashboardModel(bitrate_bps=500_000, window_s=1.0)
    # 1000 frames of 135 bits spread over 1 s: 135 kbit/s = 27 % of 500 kbit/s
    for i in range(1000):
        model.feed(i * 0.001, None, 135)
    stats = model.stats()
    assert stats.frames_per_s == 1000.0
    assert stats.bus_load_pct == pytest.approx(27.0)
    assert model.stats(now_s=10.0).frames_per_s == 0.0  # window ages when frames stop
    summary = json.loads(json.dumps(model.summary()))
    assert summary["frames_total"] == 1000
    assert summary["bus_load_pct"] == pytest.approx(100 * 135_000 / (500_000 * 0.999), abs=0.01)
    assert summary["bus_load_peak_pct"] == pytest.approx(27.0)
    assert summary["corners"] == {"FL": None, "FR": None, "RL": None, "RR": None}


def test_listener_bus_load_from_real_frame_lengths() -> None:
    model, listener, _ = make()
    frames = [damper_status(c, "OK", 30000 + i, i) for i, c in enumerate(["FL", "FR", "RL", "RR"])]
    for msg in frames:
        listener.on_message_received(msg)
    # 8-byte standard frames: 111 bits unstuffed, at most 135 with worst-case stuffing
    assert 4 * 111 <= model.bits_total <= 4 * 135


def test_model_rejects_bad_parameters() -> None:
    with pytest.raises(ValueError, match="bitrate"):
        DashboardModel(bitrate_bps=0)
    with pytest.raises(ValueError, match="corner"):
        DashboardModel().feed(0.0, DamperStatus("XX", "OK", 1.0, 0.0, 0, 0.0))


def test_time_scale_reports_rates_per_bus_second() -> None:
    """At --speedup 10 a wall second carries 10 bus seconds: 1000 frames of 135 bits in one
    wall second are 100 frames/s and 2.7 % of 500 kbit/s in bus time."""
    from tools.dashboard.model import DamperStatus, DashboardModel

    model = DashboardModel(time_scale=10.0)
    for i in range(1000):
        model.feed(i / 1000.0, DamperStatus("FL", "OK", 1.0, 90.0, 0, 10.0), 135)
    stats = model.stats()
    assert stats.frames_per_s == pytest.approx(100.0)
    assert stats.bus_load_pct == pytest.approx(2.7)
    summary = model.summary()
    assert summary["bus_load_pct"] == pytest.approx(100.0 * 1000 * 135 / (500_000 * 9.99), rel=1e-3)
