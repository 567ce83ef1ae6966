"""The ECU node's event memory, freeze frames and latest damper status as its UDS server
sees them (`ecu.uds_server.DiagnosticTarget`), in the byte layouts of docs/dtc.md."""

from __future__ import annotations

from importlib import metadata
from typing import Any

from ecu.core.dtc import DTC_CODES, DTC_TABLE
from ecu.core.freeze_frame import SnapshotRecord
from ecu.node import EcuNode
from ecu.uds_server import DID_CYCLE_TIME, DID_DAMPER_STATUS, DID_LOAD, DID_SENSOR_COUNTS

__all__ = ["NodeDiagnostics", "cycle_time_bytes", "damper_status_bytes",
           "fault_detection_counter", "load_status_bytes", "sensor_counts_bytes",
           "snapshot_record_data", "software_version_bytes"]

FDC_FAILED = 127  # ISO 14229-1 DTCFaultDetectionCounter at the failed threshold
FDC_PASSED = -128  # ... at the passed threshold


def fault_detection_counter(counter_s16: int, fail_threshold: int, pass_threshold: int) -> int:
    """The debounce counter scaled to ISO 14229-1's -128..+127 (+127: failed threshold,
    -128: passed threshold), truncated toward zero."""
    if counter_s16 >= 0:
        return min(FDC_FAILED, counter_s16 * FDC_FAILED // fail_threshold)
    return max(FDC_PASSED, -((-counter_s16) * -FDC_PASSED // -pass_threshold))


def software_version_bytes() -> bytes:
    """DID 0xF195: "shockbench <installed version>" in ASCII."""
    try:
        version = metadata.version("shockbench")
    except metadata.PackageNotFoundError:
        version = "unknown"
    return f"shockbench {version}".encode("ascii")


def _clip(value: int, top: int) -> int:
    return 0 if value < 0 else (top if value > top else value)


def damper_status_bytes(state: int, health_q15: int, confidence_halfpct: int,
                        vrel_rms_q6_mmps: int) -> bytes:
    """DID 0xFD0c: state (u8), health (u16, Q15), confidence (u8, 0.5 %), relative-velocity
    rms (u16, 1/64 mm/s); each clipped to its field."""
    return (bytes((_clip(state, 0xFF),)) + _clip(health_q15, 0xFFFF).to_bytes(2, "big")
            + bytes((_clip(confidence_halfpct, 0xFF),))
            + _clip(vrel_rms_q6_mmps, 0xFFFF).to_bytes(2, "big"))


def load_status_bytes(load_kg: int, ride_load_kg: int, near_stop_q15: int,
                      ride_trusted: bool) -> bytes:
    """DID 0xFD1c: load estimate (u16 kg), ride-height load (u16 kg), near-stop share (u16,
    Q15), ride height trusted (u8, 0 / 1)."""
    return (_clip(load_kg, 0xFFFF).to_bytes(2, "big")
            + _clip(ride_load_kg, 0xFFFF).to_bytes(2, "big")
            + _clip(near_stop_q15, 0xFFFF).to_bytes(2, "big") + bytes((1 if ride_trusted else 0,)))


def cycle_time_bytes(cycle_u16: int, tick_u32: int, speed_q9_7: int) -> bytes:
    """DID 0xFD20: operation cycles since the clear (u16), ticks into that cycle (u32),
    vehicle speed (u16, 1/128 km/h; 0xFFFF unknown)."""
    speed = 0xFFFF if not 0 <= speed_q9_7 < 0xFFFF else speed_q9_7
    return cycle_u16.to_bytes(2, "big") + tick_u32.to_bytes(4, "big") + speed.to_bytes(2, "big")


def sensor_counts_bytes(body_q4_11: int, wheel_q4_11: int, ride_s12: int) -> bytes:
    """DID 0xFD3c: body and wheel accelerometer counts, RIDE_HEIGHT raw (s16 each)."""
    return b"".join(v.to_bytes(2, "big", signed=True) for v in (body_q4_11, wheel_q4_11, ride_s12))


def snapshot_record_data(record: SnapshotRecord, corner: int) -> list[tuple[int, bytes]]:
    """A freeze frame as (DID, data) pairs: DID_CYCLE_TIME, and the corner's damper status,
    load and sensor-count DIDs, as they read on the step its DTC failed."""
    time = cycle_time_bytes(record.cycle_u16, record.tick_u32, record.speed_q9_7)
    sensors = sensor_counts_bytes(record.body_q4_11, record.wheel_q4_11, record.ride_s12)
    return [(DID_CYCLE_TIME, time),
            (DID_DAMPER_STATUS + corner,
             damper_status_bytes(record.state_u8, record.health_u16, record.confidence_u8,
                                 record.vrel_rms_u16)),
            (DID_LOAD + corner,
             load_status_bytes(record.load_kg_u16, record.ride_load_kg_u16,
                               record.near_stop_u16, bool(record.ride_trusted_u8))),
            (DID_SENSOR_COUNTS + corner, sensors)]


class NodeDiagnostics:
    """Reads the core's event memory (`core.dtc`), freeze frames (`core.freeze`), estimator
    and the node's last output; clears through the core and tells the node."""

    def __init__(self, node: EcuNode, core: Any) -> None:
        self.node = node
        self.core = core  # ecu.core.pipeline.EcuCore
        self.dtc = core.dtc
        self.estimator = core.estimator
        self.reset_requested: int | None = None  # ECUReset type, for the owner to perform
        self._version = software_version_bytes()

    def dtc_codes(self) -> tuple[int, ...]:
        return DTC_CODES

    def dtc_status(self) -> tuple[int, ...]:
        return self.dtc.status_bytes()

    def dtc_counters(self, index: int) -> dict[str, int]:
        d = self.dtc
        return {"failed_cycles_u8": d.failed_cycles_u8[index],
                "healing_cycles_u8": d.healing_cycles_u8[index],
                "aging_cycles_u8": d.aging_cycles_u8[index],
                "occurrences_u8": self.core.freeze.occurrences_u8[index]}

    def snapshot_record(self, index: int, number: int) -> list[tuple[int, bytes]] | None:
        record = self.core.freeze.record(index, number)
        if record is None:
            return None
        return snapshot_record_data(record, DTC_TABLE[index].corner)

    def fault_detection_counter(self, index: int) -> int:
        debounce = self.dtc.config.kinds[DTC_TABLE[index].kind].debounce
        return fault_detection_counter(self.dtc.debounce_s16[index], debounce.fail_threshold,
                                       debounce.pass_threshold)

    def clear_dtcs(self, index: int | None = None) -> None:
        self.core.clear_dtcs(index)
        self.node.dtcs_changed(self.dtc.status_bytes(), self.dtc.amber_lamp())

    def damper_status(self, corner: int) -> bytes | None:
        """DAMPER_STATUS content of ``corner``: state (u8), health (u16, Q15), confidence
        (u8, 0.5 %), relative-velocity rms (u16, 1/64 mm/s); None before the first tick."""
        out = self.node.last_output
        if out is None:
            return None
        s = out.corners[corner]
        return damper_status_bytes(s.state, s.health_q15, s.confidence_halfpct,
                                   s.vrel_rms_q6_mmps)

    def load_status(self, corner: int) -> bytes:
        """What the corner's verdict rests on: the accelerometer load estimate (u16 kg, 0
        before the first solve), the ride-height load the references use (u16 kg, 0 when
        not used), the near-stop share of the time (u16, Q15) and whether the ride height
        is trusted (u8, 0 / 1)."""
        est = self.estimator
        return load_status_bytes(est.ms_est_kg[corner], est.ride_load_kg(corner),
                                 est.stop_frac_q15[corner], est.ride_trusted[corner])

    def cycle_time(self) -> bytes:
        """Cycles since the clear and ticks into this cycle (the freeze frames' clock), and
        the VEHICLE_SPEED the node holds (unknown when stale, as the core is given it)."""
        ff = self.core.freeze
        return cycle_time_bytes(ff.cycle_u16, ff.tick_u32,
                                self.node.speed_at(self.node.aligner.newest))

    def sensor_counts(self, corner: int) -> bytes | None:
        """The corner's latest valid body and wheel counts and the ride value the estimator
        holds; None before the first step."""
        if self.node.last_output is None:
            return None
        return sensor_counts_bytes(*self.core.latest_samples(corner))

    def software_version(self) -> bytes:
        return self._version

    def request_reset(self, reset_type: int) -> None:
        self.reset_requested = reset_type

    def set_dtc_setting(self, on: bool) -> None:
        self.dtc.dtc_setting_on = on
