"""The ECU node's event memory and latest damper status as its UDS server sees them
(`ecu.uds_server.DiagnosticTarget`)."""

from __future__ import annotations

from importlib import metadata
from typing import Any

from ecu.core.dtc import DTC_CODES, DTC_TABLE, DtcManager
from ecu.node import EcuNode

__all__ = ["NodeDiagnostics", "fault_detection_counter"]

FDC_FAILED = 127  # ISO 14229-1 DTCFaultDetectionCounter at the failed threshold
FDC_PASSED = -128  # ... at the passed threshold


def fault_detection_counter(counter_s16: int, fail_threshold: int, pass_threshold: int) -> int:
    """The debounce counter scaled to ISO 14229-1's -128..+127 (+127: failed threshold,
    -128: passed threshold), truncated toward zero."""
    if counter_s16 >= 0:
        return min(FDC_FAILED, counter_s16 * FDC_FAILED // fail_threshold)
    return max(FDC_PASSED, -((-counter_s16) * -FDC_PASSED // -pass_threshold))


def _clip(value: int, top: int) -> int:
    return 0 if value < 0 else (top if value > top else value)


class NodeDiagnostics:
    """Reads `dtc` (the core's DtcManager) and the node's last output; clears through both."""

    def __init__(self, node: EcuNode, dtc: DtcManager, estimator: Any = None) -> None:
        self.node = node
        self.dtc = dtc
        self.estimator = estimator  # the core's DamperEstimator (load_status), if any
        try:
            version = metadata.version("shockbench")
        except metadata.PackageNotFoundError:
            version = "unknown"
        self._version = f"shockbench {version}".encode("ascii")

    def dtc_codes(self) -> tuple[int, ...]:
        return DTC_CODES

    def dtc_status(self) -> tuple[int, ...]:
        return self.dtc.status_bytes()

    def dtc_counters(self, index: int) -> dict[str, int]:
        d = self.dtc
        return {"failed_cycles_u8": d.failed_cycles_u8[index],
                "healing_cycles_u8": d.healing_cycles_u8[index],
                "aging_cycles_u8": d.aging_cycles_u8[index]}

    def fault_detection_counter(self, index: int) -> int:
        debounce = self.dtc.config.kinds[DTC_TABLE[index].kind].debounce
        return fault_detection_counter(self.dtc.debounce_s16[index], debounce.fail_threshold,
                                       debounce.pass_threshold)

    def clear_dtcs(self) -> None:
        self.dtc.clear()
        self.node.dtcs_changed(self.dtc.status_bytes(), self.dtc.amber_lamp())

    def damper_status(self, corner: int) -> bytes | None:
        """DAMPER_STATUS content of ``corner``: state (u8), health (u16, Q15), confidence
        (u8, 0.5 %), relative-velocity rms (u16, 1/64 mm/s); None before the first tick."""
        out = self.node.last_output
        if out is None:
            return None
        s = out.corners[corner]
        return (bytes((_clip(s.state, 0xFF),)) + _clip(s.health_q15, 0xFFFF).to_bytes(2, "big")
                + bytes((_clip(s.confidence_halfpct, 0xFF),))
                + _clip(s.vrel_rms_q6_mmps, 0xFFFF).to_bytes(2, "big"))

    def load_status(self, corner: int) -> bytes:
        """What the corner's verdict rests on: the accelerometer load estimate (u16 kg, 0
        before the first solve), the ride-height load the references use (u16 kg, 0 when
        not used), the near-stop share of the time (u16, Q15) and whether the ride height
        is trusted (u8, 0 / 1). All zero without an estimator."""
        est = self.estimator
        if est is None:
            return bytes(7)
        return (_clip(est.ms_est_kg[corner], 0xFFFF).to_bytes(2, "big")
                + _clip(est.ride_load_kg(corner), 0xFFFF).to_bytes(2, "big")
                + _clip(est.stop_frac_q15[corner], 0xFFFF).to_bytes(2, "big")
                + bytes((1 if est.ride_trusted[corner] else 0,)))

    def software_version(self) -> bytes:
        return self._version
