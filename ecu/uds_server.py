"""The ECU's diagnostic server: ISO 14229-1 (UDS) services on the DTC memory and the damper
status, request bytes in, response bytes out (the ISO-TP transport is ecu/uds_transport.py).

Services (docs/dtc.md, "Reading and clearing the DTCs over UDS"):
- 0x10 DiagnosticSessionControl: default (0x01) and extended (0x03) session; the extended
  session falls back to default after ``S3_SERVER_S`` without a request.
- 0x3E TesterPresent (0x00, with or without suppressPosRspMsgIndicationBit).
- 0x85 ControlDTCSetting: off (0x02) freezes every DTC against monitor reports, on (0x01)
  resumes; only in the extended session (else 0x7F), optionally with groupOfDTC FFFFFF;
  back to the default session (10 01, or S3 running out) switches it on again.
- 0x11 ECUReset: hardReset (0x01) and softReset (0x03). The target is asked for the reset;
  its owner performs it after the response has gone out (ISO 14229-1 10.3).
- 0x19 ReadDTCInformation: 0x01 reportNumberOfDTCByStatusMask, 0x02 reportDTCByStatusMask,
  0x03 reportDTCSnapshotIdentification and 0x04 reportDTCSnapshotRecordByDTCNumber (freeze
  frames: record 0x01 the first failure since the clear, 0x02 the latest; 0xFF both; each
  record four DIDs), 0x06 reportDTCExtDataRecordByDTCNumber (records 0x01 failed, 0x02
  passed and 0x03 aging operation cycles, 0x04 occurrences; 0xFF all), 0x0A
  reportSupportedDTC, 0x14 reportDTCFaultDetectionCounter (the DTCs whose counter, scaled
  to -128..+127, lies in 1..126: prefailed, not yet failed).
- 0x14 ClearDiagnosticInformation, groupOfDTC 0xFFFFFF (all groups) or one DTC of the table.
- 0x22 ReadDataByIdentifier: ``DID_DAMPER_STATUS`` + corner (0xFD00..0xFD03), ``DID_LOAD``
  + corner (0xFD10..0xFD13: what the corner's verdict rests on), ``DID_CYCLE_TIME``
  (0xFD20), ``DID_SENSOR_COUNTS`` + corner (0xFD30..0xFD33: the latest valid raw samples)
  and ``DID_SOFTWARE_VERSION`` (0xF195), several DIDs per request; the freeze frames hold
  the same DIDs as they read when the DTC failed.

Anything else gets the negative response ISO 14229-1 prescribes (0x7F, SID, NRC), checked
in its order: service, session, length, sub-function, data. A functionally addressed request gets
no 0x11 / 0x12 / 0x31 negative response (ISO 14229-1 7.5).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

__all__ = [
    "DID_CYCLE_TIME", "DID_DAMPER_STATUS", "DID_LOAD", "DID_SENSOR_COUNTS",
    "DID_SOFTWARE_VERSION", "DiagnosticTarget", "NRC", "S3_SERVER_S", "SNAPSHOT_RECORDS",
    "STATUS_AVAILABILITY_MASK", "UdsServer",
]

#: Every bit of the ISO 14229-1 DTC status byte is supported (docs/dtc.md).
STATUS_AVAILABILITY_MASK = 0xFF
DTC_FORMAT_ISO14229_1 = 0x01  # DTCFormatIdentifier of reportNumberOfDTCByStatusMask
DID_DAMPER_STATUS = 0xFD00  # + corner 0..3: state, health, confidence, relative velocity rms
DID_LOAD = 0xFD10  # + corner 0..3: load estimate, ride load, near-stop share, ride trusted
DID_CYCLE_TIME = 0xFD20  # cycles since the clear, ticks into this cycle, vehicle speed
DID_SENSOR_COUNTS = 0xFD30  # + corner: body, wheel counts, ride-height raw
DID_SOFTWARE_VERSION = 0xF195  # systemSupplierECUSoftwareVersionNumber (ISO 14229-1 C.1)
CLEAR_ALL_GROUPS = 0xFFFFFF
P2_SERVER_MS = 50  # response time the server guarantees (DiagnosticSessionControl record)
P2_STAR_SERVER_10MS = 500  # 5 s, after a responsePending (never sent here)
S3_SERVER_S = 5.0  # a non-default session without a request this long ends (ISO 14229-2)
DTC_SETTING_ON = 0x01  # ControlDTCSetting DTCSettingType
DTC_SETTING_OFF = 0x02
RESET_HARD = 0x01  # ECUReset resetType: as a power cycle
RESET_SOFT = 0x03  # ... restart of the application (here the same: the core restarts)
SESSION_DEFAULT = 0x01
SESSION_EXTENDED = 0x03
# extended data records of 0x19 0x06: record number -> the DtcManager counter it reports
EXT_RECORDS = {0x01: "failed_cycles_u8", 0x02: "healing_cycles_u8", 0x03: "aging_cycles_u8",
               0x04: "occurrences_u8"}
EXT_ALL_RECORDS = 0xFF
SNAPSHOT_RECORDS = (0x01, 0x02)  # DTCSnapshotRecordNumber: first failure, latest failure
SNAPSHOT_ALL_RECORDS = 0xFF


class NRC:
    """ISO 14229-1 negative response codes used here (Table A.1)."""

    GENERAL_REJECT = 0x10
    SERVICE_NOT_SUPPORTED = 0x11
    SUBFUNCTION_NOT_SUPPORTED = 0x12
    INCORRECT_LENGTH = 0x13
    CONDITIONS_NOT_CORRECT = 0x22
    REQUEST_OUT_OF_RANGE = 0x31
    SERVICE_NOT_SUPPORTED_IN_ACTIVE_SESSION = 0x7F


_SUPPRESSED_WHEN_FUNCTIONAL = {NRC.SERVICE_NOT_SUPPORTED, NRC.SUBFUNCTION_NOT_SUPPORTED,
                               NRC.REQUEST_OUT_OF_RANGE,
                               NRC.SERVICE_NOT_SUPPORTED_IN_ACTIVE_SESSION}


class DiagnosticTarget(Protocol):
    """What the server reads and clears: the ECU's event memory and latest status."""

    def dtc_codes(self) -> tuple[int, ...]: ...
    def dtc_status(self) -> tuple[int, ...]: ...
    def dtc_counters(self, index: int) -> dict[str, int]: ...
    def fault_detection_counter(self, index: int) -> int: ...
    def snapshot_record(self, index: int, number: int) -> list[tuple[int, bytes]] | None: ...
    def clear_dtcs(self, index: int | None = None) -> None: ...
    def damper_status(self, corner: int) -> bytes | None: ...
    def load_status(self, corner: int) -> bytes: ...
    def cycle_time(self) -> bytes: ...
    def sensor_counts(self, corner: int) -> bytes | None: ...
    def software_version(self) -> bytes: ...
    def request_reset(self, reset_type: int) -> None: ...
    def set_dtc_setting(self, on: bool) -> None: ...


class _Negative(Exception):
    def __init__(self, nrc: int) -> None:
        super().__init__(f"NRC {nrc:#04x}")
        self.nrc = nrc


@dataclass
class UdsServer:
    """ISO 14229-1 services over a `DiagnosticTarget`; `handle` answers one request."""

    target: DiagnosticTarget
    clock_s: Callable[[], float]
    session: int = SESSION_DEFAULT
    last_request_s: float = 0.0

    def handle(self, request: bytes, functional: bool = False) -> bytes | None:
        """The response to one request (None: no response, as suppressed or for an empty
        request)."""
        if not request:
            return None
        now = self.clock_s()
        if self.session != SESSION_DEFAULT and now - self.last_request_s > S3_SERVER_S:
            self._enter_session(SESSION_DEFAULT)
        self.last_request_s = now
        sid = request[0]
        suppress = False
        try:
            handler = _HANDLERS.get(sid)
            if handler is None:
                raise _Negative(NRC.SERVICE_NOT_SUPPORTED)
            suppress = len(request) > 1 and sid in _WITH_SUBFUNCTION and bool(request[1] & 0x80)
            response = handler(self, request)
        except _Negative as neg:
            if functional and neg.nrc in _SUPPRESSED_WHEN_FUNCTIONAL:
                return None
            return bytes((0x7F, sid, neg.nrc))
        return None if suppress else response

    # ---- services ------------------------------------------------------------------------
    def _session_control(self, req: bytes) -> bytes:
        _length(req, 2)
        sub = req[1] & 0x7F
        if sub not in (SESSION_DEFAULT, SESSION_EXTENDED):
            raise _Negative(NRC.SUBFUNCTION_NOT_SUPPORTED)
        self._enter_session(sub)
        return bytes((0x50, sub)) + P2_SERVER_MS.to_bytes(2, "big") + \
            P2_STAR_SERVER_10MS.to_bytes(2, "big")

    def _enter_session(self, session: int) -> None:
        if session == SESSION_DEFAULT:
            self.target.set_dtc_setting(True)  # ISO 14229-1: DTC setting ends with the session
        self.session = session

    def _control_dtc_setting(self, req: bytes) -> bytes:
        if self.session == SESSION_DEFAULT:  # ISO 14229-1: before the length check
            raise _Negative(NRC.SERVICE_NOT_SUPPORTED_IN_ACTIVE_SESSION)
        if len(req) not in (2, 5):
            raise _Negative(NRC.INCORRECT_LENGTH)
        setting = req[1] & 0x7F
        if setting not in (DTC_SETTING_ON, DTC_SETTING_OFF):
            raise _Negative(NRC.SUBFUNCTION_NOT_SUPPORTED)
        if len(req) == 5 and int.from_bytes(req[2:5], "big") != CLEAR_ALL_GROUPS:
            raise _Negative(NRC.REQUEST_OUT_OF_RANGE)
        self.target.set_dtc_setting(setting == DTC_SETTING_ON)
        return bytes((0xC5, setting))

    def _ecu_reset(self, req: bytes) -> bytes:
        _length(req, 2)
        reset_type = req[1] & 0x7F
        if reset_type not in (RESET_HARD, RESET_SOFT):
            raise _Negative(NRC.SUBFUNCTION_NOT_SUPPORTED)
        self.target.request_reset(reset_type)
        return bytes((0x51, reset_type))

    def _tester_present(self, req: bytes) -> bytes:
        _length(req, 2)
        if req[1] & 0x7F != 0x00:
            raise _Negative(NRC.SUBFUNCTION_NOT_SUPPORTED)
        return bytes((0x7E, 0x00))

    def _clear(self, req: bytes) -> bytes:
        _length(req, 4)
        group = int.from_bytes(req[1:4], "big")
        self.target.clear_dtcs(None if group == CLEAR_ALL_GROUPS else self._dtc_index(group))
        return bytes((0x54,))

    def _read_dtc_information(self, req: bytes) -> bytes:
        if len(req) < 2:
            raise _Negative(NRC.INCORRECT_LENGTH)
        sub = req[1]
        handler = _READ_DTC.get(sub)
        if handler is None:
            raise _Negative(NRC.SUBFUNCTION_NOT_SUPPORTED)
        return bytes((0x59, sub)) + handler(self, req)

    def _dtc_count(self, req: bytes) -> bytes:
        _length(req, 3)
        n = sum(1 for st in self.target.dtc_status() if st & req[2])
        return bytes((STATUS_AVAILABILITY_MASK, DTC_FORMAT_ISO14229_1)) + n.to_bytes(2, "big")

    def _dtc_by_status(self, req: bytes) -> bytes:
        _length(req, 3)
        return bytes((STATUS_AVAILABILITY_MASK,)) + self._records(req[2])

    def _supported_dtcs(self, req: bytes) -> bytes:
        _length(req, 2)
        return bytes((STATUS_AVAILABILITY_MASK,)) + self._records(None)

    def _snapshot_identification(self, req: bytes) -> bytes:
        _length(req, 2)
        out = bytearray()
        for index, code in enumerate(self.target.dtc_codes()):
            for number in SNAPSHOT_RECORDS:
                if self.target.snapshot_record(index, number) is not None:
                    out += code.to_bytes(3, "big") + bytes((number,))
        return bytes(out)

    def _snapshot_records(self, req: bytes) -> bytes:
        index, record, out = self._dtc_record_request(req, SNAPSHOT_RECORDS,
                                                      SNAPSHOT_ALL_RECORDS)
        for number in SNAPSHOT_RECORDS:  # a record not stored: left out (ISO 14229-1)
            data = self.target.snapshot_record(index, number) if record in (
                number, SNAPSHOT_ALL_RECORDS) else None
            if data is not None:
                out += bytes((number, len(data)))
                for did, value in data:
                    out += did.to_bytes(2, "big") + value
        return bytes(out)

    def _extended_data(self, req: bytes) -> bytes:
        index, record, out = self._dtc_record_request(req, tuple(EXT_RECORDS), EXT_ALL_RECORDS)
        counters = self.target.dtc_counters(index)
        for number, name in EXT_RECORDS.items():
            if record in (number, EXT_ALL_RECORDS):
                out += bytes((number, counters[name]))
        return bytes(out)

    def _fault_detection_counters(self, req: bytes) -> bytes:
        _length(req, 2)
        out = bytearray()
        for index, code in enumerate(self.target.dtc_codes()):
            fdc = self.target.fault_detection_counter(index)
            if 0 < fdc < 127:  # ISO 14229-1: the prefailed ones, not yet failed
                out += code.to_bytes(3, "big") + (fdc & 0xFF).to_bytes(1, "big")
        return bytes(out)

    def _read_data(self, req: bytes) -> bytes:
        if len(req) < 3 or len(req) % 2 == 0:
            raise _Negative(NRC.INCORRECT_LENGTH)
        out = bytearray((0x62,))
        for k in range(1, len(req), 2):
            did = int.from_bytes(req[k:k + 2], "big")
            out += req[k:k + 2] + self._did(did)
        return bytes(out)

    # ---- helpers -------------------------------------------------------------------------
    def _dtc_record_request(self, req: bytes, numbers: tuple[int, ...], every: int
                            ) -> tuple[int, int, bytearray]:
        """(DTC index, record number, the response's DTC and status) of a request of the
        form SID, sub-function, DTC (3 bytes), record number (``every``: all)."""
        _length(req, 6)
        index = self._dtc_index(int.from_bytes(req[2:5], "big"))
        record = req[5]
        if record != every and record not in numbers:
            raise _Negative(NRC.REQUEST_OUT_OF_RANGE)
        return index, record, bytearray(req[2:5]) + bytes((self.target.dtc_status()[index],))

    def _records(self, mask: int | None) -> bytes:
        """DTC and status of every DTC (mask None) or of those with a bit of mask set."""
        out = bytearray()
        for code, st in zip(self.target.dtc_codes(), self.target.dtc_status(), strict=True):
            if mask is None or st & mask:
                out += code.to_bytes(3, "big") + bytes((st,))
        return bytes(out)

    def _dtc_index(self, code: int) -> int:
        try:
            return self.target.dtc_codes().index(code)
        except ValueError:
            raise _Negative(NRC.REQUEST_OUT_OF_RANGE) from None

    def _did(self, did: int) -> bytes:
        if did == DID_SOFTWARE_VERSION:
            return self.target.software_version()
        if 0 <= did - DID_LOAD < 4:
            return self.target.load_status(did - DID_LOAD)
        if did == DID_CYCLE_TIME:
            return self.target.cycle_time()
        if 0 <= did - DID_SENSOR_COUNTS < 4:
            counts = self.target.sensor_counts(did - DID_SENSOR_COUNTS)
            if counts is None:  # no sample processed yet
                raise _Negative(NRC.CONDITIONS_NOT_CORRECT)
            return counts
        corner = did - DID_DAMPER_STATUS
        if 0 <= corner < 4:
            data = self.target.damper_status(corner)
            if data is None:  # no sample processed yet
                raise _Negative(NRC.CONDITIONS_NOT_CORRECT)
            return data
        raise _Negative(NRC.REQUEST_OUT_OF_RANGE)


def _length(req: bytes, n: int) -> None:
    if len(req) != n:
        raise _Negative(NRC.INCORRECT_LENGTH)


_HANDLERS: dict[int, Callable[[UdsServer, bytes], bytes]] = {
    0x10: UdsServer._session_control,
    0x11: UdsServer._ecu_reset,
    0x14: UdsServer._clear,
    0x19: UdsServer._read_dtc_information,
    0x22: UdsServer._read_data,
    0x3E: UdsServer._tester_present,
    0x85: UdsServer._control_dtc_setting,
}
_WITH_SUBFUNCTION = {0x10, 0x11, 0x3E, 0x85}  # 0x19 has no suppressPosRspMsgIndicationBit
_READ_DTC: dict[int, Callable[[UdsServer, bytes], bytes]] = {
    0x01: UdsServer._dtc_count,
    0x02: UdsServer._dtc_by_status,
    0x03: UdsServer._snapshot_identification,
    0x04: UdsServer._snapshot_records,
    0x06: UdsServer._extended_data,
    0x0A: UdsServer._supported_dtcs,
    0x14: UdsServer._fault_detection_counters,
}

