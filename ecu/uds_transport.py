"""ISO 15765-2 (ISO-TP) transport of the ECU's diagnostic server, with can-isotp's
`TransportLayerLogic` driven from the ECU's own receive loop (no thread): frames for the
diagnostic ids in, `poll` to advance the transport, responses out on `send`.

Addressing (normal, 11 bit; docs/dtc.md): physical requests on ``REQUEST_ID``, functional
requests (single frames, e.g. TesterPresent to every ECU) on ``FUNCTIONAL_ID``, responses on
``RESPONSE_ID``. Frames are padded to 8 bytes with ``PADDING``.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import Protocol

import can
import isotp

from ecu.uds_server import NRC


class RequestHandler(Protocol):
    """What the endpoint serves: `ecu.uds_server.UdsServer`, or `ecu.c_node.CUdsServer`."""

    def handle(self, request: bytes, functional: bool = False) -> bytes | None: ...

__all__ = ["DIAGNOSTIC_IDS", "FUNCTIONAL_ID", "PADDING", "REQUEST_ID", "RESPONSE_ID", "UdsEndpoint",
           "check_ids", "isotp_params"]

REQUEST_ID = 0x7A2  # physical request to this ECU (manufacturer range, not OBD's 0x7E0..)
RESPONSE_ID = 0x7AA  # its responses (request + 8, as OBD pairs them)
FUNCTIONAL_ID = 0x7DF  # functional request to all ECUs (ISO 15765-4)
#: the default diagnostic (ISO-TP) ids: what a log or a listener sees of a UDS session
DIAGNOSTIC_IDS = frozenset((REQUEST_ID, RESPONSE_ID, FUNCTIONAL_ID))
PADDING = 0xCC


def check_ids(request_id: int, response_id: int, functional_id: int | None) -> None:
    """ValueError unless the ids are 11-bit and differ from each other."""
    for name, value in (("request", request_id), ("response", response_id),
                        ("functional", functional_id)):
        if value is not None and not 0 <= value <= 0x7FF:
            raise ValueError(f"UDS {name} id {value:#x} is not an 11-bit CAN id")
    ids = [i for i in (request_id, response_id, functional_id) if i is not None]
    if len(set(ids)) != len(ids):
        raise ValueError(f"UDS request id {request_id:#x}, response id {response_id:#x} and "
                         f"functional id {functional_id:#x} must differ"
                         if functional_id is not None else
                         f"UDS request id {request_id:#x} and response id {response_id:#x} "
                         "must differ")


def isotp_params() -> dict[str, object]:
    """can-isotp parameters both ends use: 8-byte frames, padded; no separation time."""
    return {"tx_padding": PADDING, "tx_data_min_length": 8, "stmin": 0, "blocksize": 0,
            "tx_data_length": 8}


class UdsEndpoint:
    """The server behind its transport; `accepts` / `on_frame` take the bus frames for it."""

    def __init__(self, server: RequestHandler, send: Callable[[can.Message], None],
                 request_id: int = REQUEST_ID, response_id: int = RESPONSE_ID,
                 functional_id: int | None = FUNCTIONAL_ID,
                 warn: Callable[[str], None] | None = None) -> None:
        check_ids(request_id, response_id, functional_id)
        self.server = server
        self.send = send
        self.warn = warn or (lambda text: None)
        self.ids = frozenset(i for i in (request_id, functional_id) if i is not None)
        self.requests = 0
        self.responses = 0
        self._busy = False  # a transfer is under way: poll on every loop
        self.errors: dict[str, int] = {}
        self._rx: dict[int, deque[isotp.CanMessage]] = {i: deque() for i in self.ids}
        self._physical = self._layer(request_id, response_id)
        # a functional request is one single frame; its response goes out physically
        self._functional = (self._layer(functional_id, response_id)
                            if functional_id is not None else None)

    def _layer(self, rxid: int, txid: int) -> isotp.TransportLayerLogic:
        queue = self._rx[rxid]
        address = isotp.Address(isotp.AddressingMode.Normal_11bits, rxid=rxid, txid=txid)
        return isotp.TransportLayerLogic(
            rxfn=lambda timeout: queue.popleft() if queue else None, txfn=self._tx,
            address=address, error_handler=self._error, params=isotp_params())

    def accepts(self, msg: can.Message) -> bool:
        """A frame for this server (a request id, 11 bit, not an error or remote frame)."""
        return (msg.arbitration_id in self.ids and not msg.is_extended_id
                and not msg.is_error_frame and not msg.is_remote_frame)

    def on_frame(self, msg: can.Message) -> None:
        """Queue one received frame for the transport and serve what it completes."""
        self._rx[msg.arbitration_id].append(isotp.CanMessage(
            arbitration_id=msg.arbitration_id, dlc=msg.dlc, data=bytes(msg.data),
            extended_id=False, is_fd=bool(msg.is_fd)))
        self.poll()

    def poll(self) -> None:
        """Advance both transport layers; answer every complete request."""
        for layer, functional in ((self._physical, False), (self._functional, True)):
            if layer is None:
                continue
            layer.process()
            while layer.available():
                request = layer.recv()
                if request is None:
                    break
                self.requests += 1
                response = self._serve(bytes(request), functional)
                if response is not None:
                    self._physical.send(response)
                    self.responses += 1
        self._physical.process()
        self._busy = (self._physical.transmitting() or self._physical.is_rx_active()
                      or (self._functional is not None and self._functional.is_rx_active()))

    def take(self, msg: can.Message | None) -> bool:
        """One pass of the owner's receive loop: serve `msg` if it is for this server
        (True: consumed), else poll if the loop woke idle (msg None) or a transfer runs
        (its timers and frames need it on every pass; when idle, not on every sensor frame:
        a poll costs 12-16 us)."""
        if msg is not None and self.accepts(msg):
            self.on_frame(msg)
            return True
        if msg is None or self._busy:
            self.poll()
        return False

    def _serve(self, request: bytes, functional: bool) -> bytes | None:
        """The server's response; a server error is warned once, counted, and answered
        with generalReject (0x10) so the ECU keeps running."""
        try:
            return self.server.handle(request, functional=functional)
        except Exception as err:  # noqa: BLE001 - a diagnostic request must not stop the ECU
            self._error(err)
            return bytes((0x7F, request[0], NRC.GENERAL_REJECT)) if request else None

    def wait_s(self, idle_s: float) -> float:
        """How long the receive loop may block: idle_s, or less while a multi-frame
        response waits for its separation time."""
        delay = self._physical.next_cf_delay()
        if self._physical.transmitting() and delay is not None:
            return min(idle_s, max(delay, 0.0))
        return idle_s

    def summary(self) -> dict[str, object]:
        return {"requests": self.requests, "responses": self.responses,
                "errors": dict(self.errors)}

    def _tx(self, msg: isotp.CanMessage) -> None:
        self.send(can.Message(arbitration_id=msg.arbitration_id, data=msg.data,
                              is_extended_id=False, is_fd=msg.is_fd, check=True))

    def _error(self, error: Exception) -> None:
        kind = type(error).__name__
        self.errors[kind] = self.errors.get(kind, 0) + 1
        if self.errors[kind] == 1:
            self.warn(f"UDS transport: {error} (further {kind}s are counted)")
