"""A UDS tester for the ECU's diagnostic server: udsoncan's client over can-isotp's
transport on a python-can bus (the other end of ecu/uds_server.py and ecu/uds_transport.py).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace
from typing import Any

import can
import isotp
import udsoncan
from udsoncan.client import Client
from udsoncan.connections import PythonIsoTpConnection

from ecu.core.dtc import DTC_TABLE
from ecu.uds_server import (
    CLEAR_ALL_GROUPS,
    DID_CYCLE_TIME,
    DID_DAMPER_STATUS,
    DID_LOAD,
    DID_SENSOR_COUNTS,
    DID_SOFTWARE_VERSION,
    EXT_RECORDS,
)
from ecu.uds_transport import REQUEST_ID, RESPONSE_ID, isotp_params
from tools.dashboard.dtc import dtc_text, status_bits

__all__ = ["CornerLoad", "CornerStatus", "DtcRecord", "FreezeFrame", "Tester", "connect"]

_KIND_BY_CODE = {e.code: (e.kind.name.lower(), e.corner) for e in DTC_TABLE}


class _Remaining(udsoncan.DidCodec):
    """A DID of any length, as ASCII text."""

    def decode(self, data: bytes) -> Any:
        return bytes(data).decode("ascii", errors="replace")

    def __len__(self) -> int:
        raise udsoncan.DidCodec.ReadAllRemainingData


@dataclass(frozen=True)
class DtcRecord:
    code: int  # 3-byte ISO 14229-1 DTC
    status: int  # ISO 14229-1 status byte
    failed_cycles: int | None = None  # extended data records 0x01..0x04, when read
    passed_cycles: int | None = None
    aging_cycles: int | None = None
    occurrences: int | None = None
    freeze_frames: tuple[FreezeFrame, ...] | None = None  # 0x19 0x04, when read

    def as_dict(self) -> dict[str, Any]:
        kind, corner = _KIND_BY_CODE.get(self.code, ("unknown", None))
        out: dict[str, Any] = {
            "dtc": dtc_text(self.code), "code": self.code, "kind": kind,
            "corner": None if corner is None else ("FL", "FR", "RL", "RR")[corner],
            "status": self.status, "status_bits": list(status_bits(self.status))}
        if self.failed_cycles is not None:
            out.update(failed_cycles=self.failed_cycles, passed_cycles=self.passed_cycles,
                       aging_cycles=self.aging_cycles, occurrences=self.occurrences)
        if self.freeze_frames is not None:
            out["freeze_frames"] = [f.as_dict() for f in self.freeze_frames]
        return out


@dataclass(frozen=True)
class FreezeFrame:
    """One DTC snapshot record: the DTC's corner when its test failed (docs/dtc.md)."""

    record: int  # 0x01 first failure since the clear, 0x02 latest
    cycle: int  # operation cycles since the clear
    ticks: int  # 5 ms ticks into that cycle
    speed_raw: int  # 1/128 km/h, 0xFFFF unknown
    status: CornerStatus
    load: CornerLoad
    body_counts: int
    wheel_counts: int
    ride_raw: int  # 0.05 mm, + = compression

    def as_dict(self) -> dict[str, Any]:
        return {"record": {1: "first", 2: "latest"}.get(self.record, str(self.record)),
                "operation_cycle": self.cycle, "time_in_cycle_s": self.ticks / 200,
                "speed_kph": None if self.speed_raw == 0xFFFF else self.speed_raw / 128,
                **self.status.as_dict(), **self.load.as_dict(),
                "body_counts": self.body_counts, "wheel_counts": self.wheel_counts,
                "ride_height_mm": self.ride_raw / 20}


@dataclass(frozen=True)
class CornerStatus:
    state: int
    health_q15: int
    confidence_halfpct: int
    vrel_rms_q6_mmps: int

    def as_dict(self) -> dict[str, Any]:
        from dbc import codec

        return {"state": codec.damper_state_names().get(self.state, str(self.state)),
                "health": round(self.health_q15 / 32768, 4),
                "confidence": self.confidence_halfpct / 200,
                "vrel_rms_mmps": round(self.vrel_rms_q6_mmps / 64, 2)}


@dataclass(frozen=True)
class CornerLoad:
    load_estimate_kg: int  # from the accelerometers' spring term; 0 before the first solve
    ride_load_kg: int  # from the ride height, where the references use it; else 0
    near_stop_q15: int  # share of the time near the bumpstop
    ride_trusted: int  # the ride-height monitor trusts the sensor (1) or not (0)

    def as_dict(self) -> dict[str, Any]:
        return {"load_estimate_kg": self.load_estimate_kg or None,
                "ride_load_kg": self.ride_load_kg or None,
                "near_stop": round(self.near_stop_q15 / 32768, 4),
                "ride_trusted": bool(self.ride_trusted)}


class Tester:
    """The services `shockbench diag` uses; udsoncan raises on timeouts and negative
    responses."""

    def __init__(self, client: Client) -> None:
        self.client = client

    def dtcs(self, status_mask: int) -> list[DtcRecord]:
        """DTCs with a status bit of status_mask set (0x19 0x02)."""
        response = self.client.get_dtc_by_status_mask(status_mask)
        assert response is not None
        return [DtcRecord(d.id, d.status.get_byte_as_int())
                for d in response.service_data.dtcs]

    def supported(self) -> list[DtcRecord]:
        """Every DTC the ECU supports, with its status (0x19 0x0A)."""
        response = self.client.get_supported_dtc()
        assert response is not None
        return [DtcRecord(d.id, d.status.get_byte_as_int())
                for d in response.service_data.dtcs]

    def with_counters(self, record: DtcRecord) -> DtcRecord:
        """record plus its operation-cycle counters (0x19 0x06, every record)."""
        response = self.client.get_dtc_extended_data_by_dtc_number(record.code, 0xFF,
                                                                   data_size=1)
        assert response is not None
        data = {r.record_number: r.raw_data[0]
                for r in response.service_data.dtcs[0].extended_data if r.raw_data}
        missing = set(EXT_RECORDS) - set(data)
        if missing:
            raise udsoncan.exceptions.InvalidResponseException(
                response, f"extended data records {sorted(missing)} missing")
        return replace(record, failed_cycles=data[0x01], passed_cycles=data[0x02],
                       aging_cycles=data[0x03], occurrences=data[0x04])

    def with_freeze_frames(self, record: DtcRecord) -> DtcRecord:
        """record plus its stored snapshot records (0x19 0x04, every record)."""
        response = self.client.get_dtc_snapshot_by_dtc_number(record.code, 0xFF)
        assert response is not None
        by_record: dict[int, dict[int, Any]] = {}
        for snap in response.service_data.dtcs[0].snapshots:
            if not isinstance(snap, udsoncan.Dtc.Snapshot) or snap.record_number is None \
                    or snap.did is None:
                raise udsoncan.exceptions.InvalidResponseException(
                    response, f"not a snapshot record: {snap!r}")
            by_record.setdefault(snap.record_number, {})[snap.did] = snap.data
        frames = []
        for number, dids in sorted(by_record.items()):
            corner = next((did - DID_SENSOR_COUNTS for did in dids
                           if 0 <= did - DID_SENSOR_COUNTS < 4), None)
            need = None if corner is None else {DID_CYCLE_TIME, DID_DAMPER_STATUS + corner,
                                                DID_LOAD + corner, DID_SENSOR_COUNTS + corner}
            if need is None or set(dids) != need:
                raise udsoncan.exceptions.InvalidResponseException(
                    response, f"snapshot record {number} holds DIDs "
                    f"{sorted(hex(d) for d in dids)}, not the four of docs/dtc.md")
            assert corner is not None
            cycle, ticks, speed = dids[DID_CYCLE_TIME]
            body, wheel, ride = dids[DID_SENSOR_COUNTS + corner]
            frames.append(FreezeFrame(number, cycle, ticks, speed,
                                      CornerStatus(*dids[DID_DAMPER_STATUS + corner]),
                                      CornerLoad(*dids[DID_LOAD + corner]), body, wheel, ride))
        return replace(record, freeze_frames=tuple(frames))

    def count(self, status_mask: int) -> int:
        response = self.client.get_number_of_dtc_by_status_mask(status_mask)
        assert response is not None
        return int(response.service_data.dtc_count or 0)

    def session(self, extended: bool) -> None:
        """DiagnosticSessionControl: the extended (0x03) or the default (0x01) session; the
        ECU falls back to default after 5 s without a request."""
        self.client.change_session(0x03 if extended else 0x01)

    def dtc_setting(self, on: bool) -> None:
        """ControlDTCSetting on (0x01) / off (0x02); needs the extended session."""
        self.client.control_dtc_setting(0x01 if on else 0x02)

    def reset(self, soft: bool = False) -> None:
        """ECUReset: hard (0x01) or soft (0x03); the ECU restarts after its response."""
        self.client.ecu_reset(0x03 if soft else 0x01)

    def clear(self, code: int = CLEAR_ALL_GROUPS) -> None:
        """ClearDiagnosticInformation: every DTC (CLEAR_ALL_GROUPS) or the one DTC ``code``."""
        self.client.clear_dtc(code)

    def corner_status(self, corner: int) -> CornerStatus:
        response = self.client.read_data_by_identifier(DID_DAMPER_STATUS + corner)
        assert response is not None
        return CornerStatus(*response.service_data.values[DID_DAMPER_STATUS + corner])

    def corner_load(self, corner: int) -> CornerLoad:
        response = self.client.read_data_by_identifier(DID_LOAD + corner)
        assert response is not None
        return CornerLoad(*response.service_data.values[DID_LOAD + corner])

    def cycle_time(self) -> tuple[int, int, int]:
        """(operation cycles since the clear, ticks into this cycle, speed raw with 0xFFFF
        unknown), DID 0xFD20."""
        response = self.client.read_data_by_identifier(DID_CYCLE_TIME)
        assert response is not None
        cycle, ticks, speed = response.service_data.values[DID_CYCLE_TIME]
        return int(cycle), int(ticks), int(speed)

    def sensor_counts(self, corner: int) -> tuple[int, int, int]:
        """(body counts, wheel counts, ride-height raw) of the corner, DID 0xFD3c."""
        response = self.client.read_data_by_identifier(DID_SENSOR_COUNTS + corner)
        assert response is not None
        body, wheel, ride = response.service_data.values[DID_SENSOR_COUNTS + corner]
        return int(body), int(wheel), int(ride)

    def software_version(self) -> str:
        response = self.client.read_data_by_identifier(DID_SOFTWARE_VERSION)
        assert response is not None
        return str(response.service_data.values[DID_SOFTWARE_VERSION])


@contextmanager
def connect(bus: can.BusABC, request_id: int = REQUEST_ID, response_id: int = RESPONSE_ID,
            timeout_s: float = 2.0) -> Iterator[Tester]:
    """A connected `Tester` on `bus` (its own ISO-TP stack thread, stopped on exit)."""
    config = dict(udsoncan.configs.default_client_config)
    config["request_timeout"] = timeout_s
    config["p2_timeout"] = timeout_s
    config["data_identifiers"] = {
        **{DID_DAMPER_STATUS + c: ">BHBH" for c in range(4)},
        **{DID_LOAD + c: ">HHHB" for c in range(4)},
        **{DID_SENSOR_COUNTS + c: ">hhh" for c in range(4)},
        DID_CYCLE_TIME: ">HLH",
        DID_SOFTWARE_VERSION: _Remaining(),
    }
    config["dtc_snapshot_did_size"] = 2
    address = isotp.Address(isotp.AddressingMode.Normal_11bits, txid=request_id, rxid=response_id)
    stack = isotp.CanStack(bus, address=address, params=isotp_params())
    connection = PythonIsoTpConnection(stack)
    with Client(connection, config=config) as client:  # type: ignore[arg-type]
        yield Tester(client)
