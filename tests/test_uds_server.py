"""The ECU's UDS server, byte for byte against ISO 14229-1's message layouts."""

from __future__ import annotations

import pytest

from ecu.diagnostics import fault_detection_counter
from ecu.uds_server import S3_SERVER_S, UdsServer

CODES = (0x5A0092, 0x5A0192, 0x5A1087)


class FakeMemory:
    """Three DTCs with fixed statuses and counters; records what the server did."""

    def __init__(self) -> None:
        self.status = [0xAF, 0x50, 0x00]
        self.fdc = [127, 0, 42]
        self.cleared = 0
        self.last_clear: int | None = -1
        self.resets: list[int] = []
        self.dtc_setting: list[bool] = []
        self.ready = True

    def dtc_codes(self) -> tuple[int, ...]:
        return CODES

    def dtc_status(self) -> tuple[int, ...]:
        return tuple(self.status)

    def dtc_counters(self, index: int) -> dict[str, int]:
        return {"failed_cycles_u8": 2 + index, "healing_cycles_u8": 7, "aging_cycles_u8": 9,
                "occurrences_u8": 4}

    def snapshot_record(self, index: int, number: int) -> list[tuple[int, bytes]] | None:
        """DTC 0 has both records, DTC 2 only its first, DTC 1 none."""
        if index == 1 or (index == 2 and number == 2):
            return None
        return [(0xFD20, bytes((0, number, 0, 0, 0x10, 0, 0x32, 0))),
                (0xFD30, bytes((0x08, 0x00, 0xF8, 0x00, 0x00, 0x14)))]

    def fault_detection_counter(self, index: int) -> int:
        return self.fdc[index]

    def clear_dtcs(self, index: int | None = None) -> None:
        self.cleared += 1
        self.last_clear = index
        if index is None:
            self.status = [0x50] * 3
        else:
            self.status[index] = 0x50

    def damper_status(self, corner: int) -> bytes | None:
        return bytes((2, 0x73, 0x33, 200, 0x01, 0x40)) if self.ready else None

    def load_status(self, corner: int) -> bytes:
        return bytes((0x02, 0x44 + corner, 0x02, 0x40, 0x10, 0x00, 1))

    def cycle_time(self) -> bytes:
        return bytes((0, 3, 0, 0, 0x4E, 0x20, 0x25, 0x80))  # cycle 3, 20000 ticks, 75 km/h

    def sensor_counts(self, corner: int) -> bytes | None:
        return bytes((0x08, corner, 0xF8, 0x00, 0xFF, 0xEC)) if self.ready else None

    def software_version(self) -> bytes:
        return b"v1"

    def request_reset(self, reset_type: int) -> None:
        self.resets.append(reset_type)

    def set_dtc_setting(self, on: bool) -> None:
        self.dtc_setting.append(on)


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


@pytest.fixture
def memory() -> FakeMemory:
    return FakeMemory()


@pytest.fixture
def clock() -> Clock:
    return Clock()


@pytest.fixture
def server(memory: FakeMemory, clock: Clock) -> UdsServer:
    return UdsServer(memory, clock)


def ask(server: UdsServer, hex_request: str, functional: bool = False) -> str | None:
    response = server.handle(bytes.fromhex(hex_request), functional)
    return None if response is None else response.hex(" ").upper()


def test_read_dtc_information_layouts(server: UdsServer) -> None:
    # 0x01: availability mask, DTCFormatIdentifier 0x01 (ISO 14229-1 DTC format), count
    assert ask(server, "19 01 08") == "59 01 FF 01 00 01"
    assert ask(server, "19 01 FF") == "59 01 FF 01 00 02"  # status 0x00 matches no mask
    # 0x02: availability mask, then DTC high / middle / low byte and status per match
    assert ask(server, "19 02 08") == "59 02 FF 5A 00 92 AF"
    assert ask(server, "19 02 50") == "59 02 FF 5A 01 92 50"  # 0xAF & 0x50 = 0
    assert ask(server, "19 02 70") == "59 02 FF 5A 00 92 AF 5A 01 92 50"
    assert ask(server, "19 02 00") == "59 02 FF"
    # 0x0A: every supported DTC, whatever its status
    assert ask(server, "19 0A") == "59 0A FF 5A 00 92 AF 5A 01 92 50 5A 10 87 00"
    # 0x06: DTC, status, then record number and data for each record asked for
    assert ask(server, "19 06 5A 01 92 FF") == "59 06 5A 01 92 50 01 03 02 07 03 09 04 04"
    assert ask(server, "19 06 5A 00 92 02") == "59 06 5A 00 92 AF 02 07"
    # 0x14: DTC and fault detection counter of the prefailed DTCs only (1..126)
    assert ask(server, "19 14") == "59 14 5A 10 87 2A"


def test_snapshot_identification_and_records(server: UdsServer) -> None:
    # 0x03: DTC and DTCSnapshotRecordNumber of every stored record
    assert ask(server, "19 03") == "59 03 5A 00 92 01 5A 00 92 02 5A 10 87 01"
    # 0x04: DTC, status, then per record its number, number of identifiers, DID + data
    rec = "{n:02X} 02 FD 20 00 {n:02X} 00 00 10 00 32 00 FD 30 08 00 F8 00 00 14"
    assert ask(server, "19 04 5A 00 92 01") == "59 04 5A 00 92 AF " + rec.format(n=1)
    assert ask(server, "19 04 5A 00 92 FF") == ("59 04 5A 00 92 AF " + rec.format(n=1) + " "
                                                 + rec.format(n=2))
    assert ask(server, "19 04 5A 10 87 FF") == "59 04 5A 10 87 00 " + rec.format(n=1)
    # a supported record number with nothing stored: DTC and status only (ISO 14229-1)
    assert ask(server, "19 04 5A 10 87 02") == "59 04 5A 10 87 00"
    assert ask(server, "19 04 5A 01 92 FF") == "59 04 5A 01 92 50"
    assert ask(server, "19 04 5A 00 92 03") == "7F 19 31"  # no such record number
    assert ask(server, "19 04 5A 00 93 01") == "7F 19 31"  # no such DTC
    assert ask(server, "19 04 5A 00 92") == "7F 19 13"
    assert ask(server, "19 03 00") == "7F 19 13"


def test_clear_all_groups(server: UdsServer, memory: FakeMemory) -> None:
    assert ask(server, "14 FF FF FF") == "54"
    assert memory.cleared == 1 and memory.status == [0x50] * 3
    assert memory.last_clear is None
    assert ask(server, "14 FF FF") == "7F 14 13"
    assert ask(server, "14 5A 00 93") == "7F 14 31"  # no such DTC (nor group)
    assert memory.cleared == 1


def test_clear_one_dtc(server: UdsServer, memory: FakeMemory) -> None:
    assert ask(server, "14 5A 10 87") == "54"  # the third DTC of the table, alone
    assert memory.cleared == 1 and memory.last_clear == 2
    assert memory.status == [0xAF, 0x50, 0x50]


def test_read_data_by_identifier(server: UdsServer, memory: FakeMemory) -> None:
    assert ask(server, "22 FD 00") == "62 FD 00 02 73 33 C8 01 40"
    assert ask(server, "22 F1 95 FD 03") == "62 F1 95 76 31 FD 03 02 73 33 C8 01 40"
    assert ask(server, "22 FD 04") == "7F 22 31"
    assert ask(server, "22 FD 13") == "62 FD 13 02 47 02 40 10 00 01"  # 583 kg, 576 kg, 1/8
    assert ask(server, "22 FD 14") == "7F 22 31"
    assert ask(server, "22 FD 20") == "62 FD 20 00 03 00 00 4E 20 25 80"
    assert ask(server, "22 FD 32") == "62 FD 32 08 02 F8 00 FF EC"  # 2050, -2048, -20
    assert ask(server, "22 FD 34") == "7F 22 31"
    assert ask(server, "22 FD 21") == "7F 22 31"
    assert ask(server, "22 FD") == "7F 22 13"
    memory.ready = False  # no sample processed yet
    assert ask(server, "22 FD 00") == "7F 22 22"
    assert ask(server, "22 FD 30") == "7F 22 22"


def test_sessions_tester_present_and_s3(server: UdsServer, clock: Clock) -> None:
    # P2 server 50 ms (0x0032), P2* server 5000 ms in 10 ms units (0x01F4)
    assert ask(server, "10 03") == "50 03 00 32 01 F4"
    assert server.session == 3
    assert ask(server, "3E 00") == "7E 00"
    assert ask(server, "3E 80") is None  # suppressPosRspMsgIndicationBit
    clock.t += S3_SERVER_S - 0.1
    ask(server, "3E 80")
    assert server.session == 3  # kept alive
    clock.t += S3_SERVER_S + 0.1
    ask(server, "3E 80")
    assert server.session == 1  # S3 ran out: back to the default session
    assert ask(server, "10 02") == "7F 10 12"  # programming session: not supported
    assert ask(server, "10 81") is None  # default session, response suppressed
    assert server.session == 1


def test_ecu_reset(server: UdsServer, memory: FakeMemory) -> None:
    assert ask(server, "11 01") == "51 01"  # hardReset
    assert ask(server, "11 83") is None  # softReset, suppressPosRspMsgIndicationBit
    assert memory.resets == [1, 3]
    assert ask(server, "11 02") == "7F 11 12"  # keyOffOnReset: not supported
    assert ask(server, "11 02", functional=True) is None
    assert ask(server, "11") == "7F 11 13"
    assert ask(server, "11 01 00") == "7F 11 13"
    assert memory.resets == [1, 3]


def test_control_dtc_setting_only_in_the_extended_session(server: UdsServer,
                                                          memory: FakeMemory,
                                                          clock: Clock) -> None:
    assert ask(server, "85 02") == "7F 85 7F"  # default session: not in this session
    assert ask(server, "85 02 00") == "7F 85 7F"  # ... checked before the length
    assert ask(server, "85 02", functional=True) is None
    assert ask(server, "10 03") == "50 03 00 32 01 F4"
    assert ask(server, "85 02") == "C5 02"  # off
    assert ask(server, "85 81 FF FF FF") is None  # on, for all groups, no response
    assert ask(server, "85 02 FF FF FF") == "C5 02"
    assert ask(server, "85 02 5A 00 92") == "7F 85 31"  # one DTC: not supported
    assert ask(server, "85 03") == "7F 85 12"
    assert ask(server, "85 02 00") == "7F 85 13"
    assert memory.dtc_setting == [False, True, False]
    clock.t += S3_SERVER_S + 0.1  # the session runs out: DTC setting on again
    assert ask(server, "3E 00") == "7E 00" and server.session == 1
    assert memory.dtc_setting == [False, True, False, True]
    assert ask(server, "10 03") == "50 03 00 32 01 F4" and ask(server, "10 01") is not None
    assert memory.dtc_setting[-1] is True  # 10 01 too


def test_negative_responses_and_their_order(server: UdsServer) -> None:
    assert ask(server, "31 01 FF 00") == "7F 31 11"  # RoutineControl: not supported
    assert ask(server, "19") == "7F 19 13"
    assert ask(server, "19 05 01") == "7F 19 12"  # snapshots by record number: not supported
    assert ask(server, "19 02") == "7F 19 13"
    assert ask(server, "19 06 5A 00 93 FF") == "7F 19 31"  # no such DTC
    assert ask(server, "19 06 5A 00 92 05") == "7F 19 31"  # no such record
    assert ask(server, "19 82 08") == "7F 19 12"  # 0x19 has no suppress bit
    assert ask(server, "3E 01") == "7F 3E 12"
    assert ask(server, "3E 00 00") == "7F 3E 13"
    assert ask(server, "") is None


def test_functional_requests_suppress_some_negative_responses(server: UdsServer) -> None:
    """ISO 14229-1 7.5: no 0x11, 0x12 or 0x31 to a functionally addressed request."""
    assert ask(server, "31 01 FF 00", functional=True) is None
    assert ask(server, "3E 01", functional=True) is None
    assert ask(server, "22 FD 09", functional=True) is None
    assert ask(server, "3E 00 00", functional=True) == "7F 3E 13"
    assert ask(server, "3E 00", functional=True) == "7E 00"


@pytest.mark.parametrize(("counter", "fail", "passed", "fdc"), [
    (0, 3, -3, 0), (1, 3, -3, 42), (2, 3, -3, 84), (3, 3, -3, 127),
    (-1, 3, -3, -42), (-3, 3, -3, -128), (100, 200, -200, 63), (-200, 200, -200, -128),
    (5, 3, -3, 127), (-9, 3, -3, -128),
])
def test_fault_detection_counter_scaling(counter: int, fail: int, passed: int,
                                         fdc: int) -> None:
    """+127 at the failed threshold, -128 at the passed one, linear between (toward 0)."""
    assert fault_detection_counter(counter, fail, passed) == fdc


def test_a_server_error_is_answered_with_general_reject_and_counted(memory: FakeMemory,
                                                                     clock: Clock) -> None:
    """The endpoint (ecu/uds_transport.py) keeps the ECU running: 7F SID 10, warned once."""
    import can

    from ecu.uds_transport import REQUEST_ID, RESPONSE_ID, UdsEndpoint

    def broken() -> tuple[int, ...]:
        raise RuntimeError("event memory unreadable")

    sent: list[can.Message] = []
    warnings: list[str] = []
    endpoint = UdsEndpoint(UdsServer(memory, clock), sent.append, warn=warnings.append)
    memory.dtc_status = broken  # type: ignore[method-assign]
    for request in ("03 19 01 08", "03 19 01 08", "02 3E 00"):
        data = bytes.fromhex(request) + b"\xcc" * (8 - len(bytes.fromhex(request)))
        endpoint.on_frame(can.Message(arbitration_id=REQUEST_ID, data=data,
                                      is_extended_id=False))
    assert [m.arbitration_id for m in sent] == [RESPONSE_ID] * 3
    assert [bytes(m.data[:4]).hex(" ").upper() for m in sent] == \
        ["03 7F 19 10", "03 7F 19 10", "02 7E 00 CC"]
    assert endpoint.errors == {"RuntimeError": 2} and len(warnings) == 1
