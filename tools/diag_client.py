"""A UDS tester for the ECU's diagnostic server: udsoncan's client over can-isotp's
transport on a python-can bus (the other end of ecu/uds_server.py and ecu/uds_transport.py).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import can
import isotp
import udsoncan
from udsoncan.client import Client
from udsoncan.connections import PythonIsoTpConnection

from ecu.core.dtc import DTC_TABLE
from ecu.uds_server import DID_DAMPER_STATUS, DID_LOAD, DID_SOFTWARE_VERSION, EXT_RECORDS
from ecu.uds_transport import REQUEST_ID, RESPONSE_ID, isotp_params
from tools.dashboard.dtc import dtc_text, status_bits

__all__ = ["CornerLoad", "CornerStatus", "DtcRecord", "Tester", "connect"]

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
    failed_cycles: int | None = None  # extended data records 0x01..0x03, when read
    passed_cycles: int | None = None
    aging_cycles: int | None = None

    def as_dict(self) -> dict[str, Any]:
        kind, corner = _KIND_BY_CODE.get(self.code, ("unknown", None))
        out: dict[str, Any] = {
            "dtc": dtc_text(self.code), "code": self.code, "kind": kind,
            "corner": None if corner is None else ("FL", "FR", "RL", "RR")[corner],
            "status": self.status, "status_bits": list(status_bits(self.status))}
        if self.failed_cycles is not None:
            out.update(failed_cycles=self.failed_cycles, passed_cycles=self.passed_cycles,
                       aging_cycles=self.aging_cycles)
        return out


@dataclass(frozen=True)
class CornerStatus:
    state: int
    health_q15: int
    confidence_halfpct: int
    vrel_rms_q6_mmps: int


@dataclass(frozen=True)
class CornerLoad:
    load_estimate_kg: int  # from the accelerometers' spring term; 0 before the first solve
    ride_load_kg: int  # from the ride height, where the references use it; else 0
    near_stop_q15: int  # share of the time near the bumpstop
    ride_trusted: int  # the ride-height monitor trusts the sensor (1) or not (0)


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
        return DtcRecord(record.code, record.status, data[0x01], data[0x02], data[0x03])

    def count(self, status_mask: int) -> int:
        response = self.client.get_number_of_dtc_by_status_mask(status_mask)
        assert response is not None
        return int(response.service_data.dtc_count or 0)

    def clear(self) -> None:
        self.client.clear_dtc(0xFFFFFF)

    def corner_status(self, corner: int) -> CornerStatus:
        response = self.client.read_data_by_identifier(DID_DAMPER_STATUS + corner)
        assert response is not None
        return CornerStatus(*response.service_data.values[DID_DAMPER_STATUS + corner])

    def corner_load(self, corner: int) -> CornerLoad:
        response = self.client.read_data_by_identifier(DID_LOAD + corner)
        assert response is not None
        return CornerLoad(*response.service_data.values[DID_LOAD + corner])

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
        DID_SOFTWARE_VERSION: _Remaining(),
    }
    address = isotp.Address(isotp.AddressingMode.Normal_11bits, txid=request_id, rxid=response_id)
    stack = isotp.CanStack(bus, address=address, params=isotp_params())
    connection = PythonIsoTpConnection(stack)
    with Client(connection, config=config) as client:  # type: ignore[arg-type]
        yield Tester(client)
