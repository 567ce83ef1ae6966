"""`shockbench ecu`: the damper-health ECU as a process on the bus.

Receives ACCEL_<C>, RIDE_HEIGHT, VEHICLE_SPEED and OPERATION_CYCLE, runs the integer firmware core
(ecu.core EcuCore) per 200 Hz tick, sends DAMPER_STATUS_<C> every 100 ms of sample time and
DTC_REPORT on change and every 1 s, and persists the DTC snapshot when it changes. Serves
UDS (ISO 14229-1 over ISO-TP) on 0x7A2 / 0x7AA, functional 0x7DF: read and clear the DTCs,
read the damper status, reset the ECU (`shockbench diag`). An ECUReset finishes the pending
ticks, saves the DTC memory and restarts the core from it (--no-persist: cleared), as a
power cycle would.
SIGTERM / SIGINT: finish the pending ticks, send a last status, save, exit 0.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

from dbc import CORNERS
from dbc import bus as canbus
from ecu import io
from ecu.node import EcuNode
from ecu.uds_transport import FUNCTIONAL_ID, REQUEST_ID, RESPONSE_ID, check_ids
from tools.cli import CliError, int_in_range
from tools.signals import stop_on_signals

IDLE_FLUSH_S = 0.2  # no frame for this long: release the pending ticks
RX_FILTERS = [
    {"can_id": min(io.ACCEL_IDS), "can_mask": 0x7FC, "extended": False},  # 0x100..0x103
    {"can_id": io.RIDE_ID, "can_mask": 0x7FF, "extended": False},
    {"can_id": io.SPEED_ID, "can_mask": 0x7FF, "extended": False},
    {"can_id": io.CYCLE_ID, "can_mask": 0x7FF, "extended": False},
]


def rx_filters(uds_ids: tuple[int, ...]) -> list[dict[str, Any]]:
    """The sensor frames plus the UDS request ids."""
    return RX_FILTERS + [{"can_id": i, "can_mask": 0x7FF, "extended": False} for i in uds_ids]


can_id = int_in_range("an 11-bit CAN id", 0, 0x7FF, "0x7A2")  # argparse type


def add_uds_id_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--uds-request-id", type=can_id, default=REQUEST_ID, metavar="ID",
                        help=f"UDS physical request id (default {REQUEST_ID:#05x})")
    parser.add_argument("--uds-response-id", type=can_id, default=RESPONSE_ID, metavar="ID",
                        help=f"UDS response id (default {RESPONSE_ID:#05x})")


def add_subparser(subparsers: Any) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "ecu", help="run the damper-health ECU on the bus",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--calibration", type=Path, default=None, metavar="JSON",
                        help="integer calibration tables (default ecu/calibration/default.json)")
    parser.add_argument("--dtc-store", type=Path, default=None, metavar="FILE",
                        help="where the DTC snapshot persists (default "
                        "~/.shockbench/dtc_snapshot.json)")
    parser.add_argument("--no-persist", action="store_true",
                        help="start with a fresh DTC memory and save nothing")
    parser.add_argument("--json", action="store_true", help="print the final summary as JSON")
    add_uds_id_arguments(parser)
    parser.add_argument("--no-uds", action="store_true",
                        help="no diagnostic server (UDS on ISO-TP)")
    add_corners_argument(parser)
    parser.add_argument("--firmware", choices=("python", "c"), default="python",
                        help="python (default): ecu/core, ecu/node.py and ecu/uds_server.py; "
                        "c: the C firmware of c/ (node, core and UDS server, compiled here "
                        "with the machine's C compiler), the same frames and responses")
    canbus.add_bus_arguments(parser)
    parser.set_defaults(run=run)
    return parser


CORNERS_HELP = ("variant coding: the corners fitted, e.g. FL for a quarter-car rig or model "
                "(default all). A corner not fitted has no sensor or damper test; its axle "
                "partner is judged alone, as a quarter car. Not for a car: its body balance "
                "needs every strut force")


def add_corners_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--corners", default=None, metavar="LIST", help=CORNERS_HELP)


def parse_corners(text: str | None) -> tuple[bool, bool, bool, bool]:
    """`--corners` text (FL,FR,... or all, any case) -> fitted flags FL FR RL RR."""
    if text is None or text.strip().lower() == "all":
        return (True, True, True, True)
    names = [t.strip().upper() for t in text.split(",") if t.strip()]
    bad = [n for n in names if n not in CORNERS]
    if bad or not names:
        raise CliError(f"--corners {text!r}: expected a comma list of "
                       f"{', '.join(CORNERS)} or 'all'"
                       + (f" (unknown: {', '.join(bad)})" if bad else ""))
    if len(set(names)) != len(names):
        raise CliError(f"--corners {text!r}: a corner is named twice")
    fl, fr, rl, rr = (n in names for n in CORNERS)
    return (fl, fr, rl, rr)


def default_dtc_store() -> Path:
    """The ECU's non-volatile DTC memory: ~/.shockbench/dtc_snapshot.json."""
    return Path.home() / ".shockbench" / "dtc_snapshot.json"


class SnapshotStore:
    """The DTC memory file, through ecu.dtc_store (atomic writes, CRC-checked loads)."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def load(self) -> tuple[int, ...] | None:
        from ecu.dtc_store import load_snapshot

        return load_snapshot(self.path).snapshot  # ecu.dtc_store logs why it starts fresh

    def save(self, snapshot: tuple[int, ...]) -> None:
        from ecu.dtc_store import save_snapshot

        save_snapshot(self.path, snapshot)


def _calibration(args: argparse.Namespace) -> Any:
    try:
        from ecu.calibration_io import load_calibration
    except ImportError as err:
        raise CliError(f"the ECU core is not available ({err})") from None
    if args.calibration is not None and not args.calibration.is_file():
        raise CliError(f"--calibration {args.calibration}: no such file")
    try:
        return load_calibration(args.calibration)
    except (ValueError, KeyError, OSError) as err:
        raise CliError(f"calibration {args.calibration or 'default'}: {err}") from None


def build_core(args: argparse.Namespace, snapshot: tuple[int, ...] | None) -> Any:
    """EcuCore from the calibration (integration point with ecu/core)."""
    calibration = _calibration(args)
    from ecu.core.pipeline import EcuCore

    fitted = parse_corners(getattr(args, "corners", None))
    try:
        return EcuCore(calibration, dtc_snapshot=snapshot, fitted=fitted)
    except ValueError as err:
        if snapshot is None:
            raise
        raise StoredMemoryRejected(str(err)) from None


class StoredMemoryRejected(ValueError):
    """The stored DTC memory is intact (its CRC matches) but does not fit this ECU."""


def core_from_store(args: argparse.Namespace, store: SnapshotStore | None,
                    snapshot: tuple[int, ...] | None) -> Any:
    """The core on the stored memory; one that does not fit this ECU (another DTC table, a
    damaged freeze frame) is moved aside to ``<file>.rejected``, named in a warning, and
    the core starts with a cleared memory."""
    try:
        return build_core(args, snapshot)
    except StoredMemoryRejected as err:
        assert store is not None
        _keep_rejected(store, str(err))
        return build_core(args, None)


def _keep_rejected(store: SnapshotStore, why: str) -> None:
    kept = store.path.with_name(store.path.name + ".rejected")
    os.replace(store.path, kept)
    print(f"shockbench ecu: warning: DTC memory {store.path} does not fit this ECU "
          f"({why}); kept as {kept}, starting with a cleared memory", file=sys.stderr)


def c_node_from_store(args: argparse.Namespace, store: SnapshotStore | None,
                      snapshot: tuple[int, ...] | None) -> Any:
    """The C firmware (ecu.c_node.CNode) on the stored memory; words it refuses are moved
    aside as `core_from_store` does, and it runs on a cleared memory."""
    from ecu.c_core import CCoreError
    from ecu.c_node import CNode
    from ecu.diagnostics import software_version_bytes

    calibration = _calibration(args)
    try:
        node = CNode(calibration, lambda msg: None, parse_corners(getattr(args, "corners", None)),
                     save_snapshot=store.save if store else None, snapshot=snapshot,
                     version=software_version_bytes(),
                     warn=lambda text: print(f"shockbench ecu: {text}", file=sys.stderr))
    except CCoreError as err:
        raise CliError(f"--firmware c: {err}") from None
    if node.refused_words is not None and store is not None:
        _keep_rejected(store, f"the C firmware refused it ({node.refused_words})")
    return node


def firmware_from_store(args: argparse.Namespace, store: SnapshotStore | None,
                        snapshot: tuple[int, ...] | None) -> Any:
    """--firmware python: the core (`core_from_store`); c: the C node (`c_node_from_store`)."""
    if getattr(args, "firmware", "python") == "c":
        return c_node_from_store(args, store, snapshot)
    return core_from_store(args, store, snapshot)


def build_uds(node: Any, send: Any, args: argparse.Namespace, core: Any = None) -> Any:
    """The UDS server behind its ISO-TP endpoint: on the core's event memory through
    NodeDiagnostics, or (core None) the C node's own server."""
    from ecu.uds_transport import UdsEndpoint

    if core is None:  # node: an ecu.c_node.CNode
        from ecu.c_node import CUdsServer

        server: Any = CUdsServer(node, time.monotonic)
    else:
        from ecu.diagnostics import NodeDiagnostics
        from ecu.uds_server import UdsServer

        server = UdsServer(NodeDiagnostics(node, core), time.monotonic)
    return UdsEndpoint(server, send, args.uds_request_id, args.uds_response_id, FUNCTIONAL_ID,
                       warn=node.warn)


def attach(firmware: Any, bus: Any, store: SnapshotStore | None,
           args: argparse.Namespace) -> tuple[Any, Any]:
    """The node around the core `firmware` (or the C node itself) on `bus`, and its UDS
    endpoint (None with --no-uds)."""
    if getattr(args, "firmware", "python") == "c":  # firmware: an ecu.c_node.CNode
        firmware.send = bus.send
        return firmware, None if args.no_uds else build_uds(firmware, bus.send, args)
    node = EcuNode(firmware, bus.send, save_snapshot=store.save if store else None)
    return node, None if args.no_uds else build_uds(node, bus.send, args, firmware)


def _summed(summaries: list[dict[str, Any]]) -> dict[str, Any]:
    """Counters of the node (or endpoint) summaries before and after resets, added up."""
    out: dict[str, Any] = {}
    for s in summaries:
        for key, value in s.items():
            if isinstance(value, dict):
                merged = out.setdefault(key, {})
                for k, v in value.items():
                    merged[k] = merged.get(k, 0) + v
            else:
                out[key] = out.get(key, 0) + value
    return out


def run(args: argparse.Namespace) -> int:
    store: SnapshotStore | None = None
    snapshot = None
    if not args.no_persist:
        path = args.dtc_store or default_dtc_store()
        if not path.parent.is_dir():
            if args.dtc_store is not None:
                raise CliError(f"--dtc-store {path}: directory {path.parent} does not exist")
            path.parent.mkdir(parents=True, exist_ok=True)
        store = SnapshotStore(path)
        try:
            snapshot = store.load()
        except (ValueError, OSError) as err:
            raise CliError(f"DTC store {path}: {err}") from None
    core = firmware_from_store(args, store, snapshot)
    uds_ids = () if args.no_uds else (args.uds_request_id, FUNCTIONAL_ID)
    if not args.no_uds:
        try:
            check_ids(args.uds_request_id, args.uds_response_id, FUNCTIONAL_ID)
        except ValueError as err:
            raise CliError(f"--uds-request-id / --uds-response-id: {err}") from None
    clash = [] if args.no_uds else \
        sorted((set(uds_ids) | {args.uds_response_id}) & (io.RX_IDS | io.TX_IDS))
    if clash:
        raise CliError(f"UDS id {clash[0]:#x} is a frame of the DBC; pick another")
    try:
        bus = canbus.open_bus(args, can_filters=rx_filters(uds_ids))
    except canbus.BusError as err:
        raise CliError(str(err)) from None
    node, diag = attach(core, bus, store, args)
    print(f"shockbench ecu: running on {bus.channel_info}", file=sys.stderr, flush=True)
    status = 0
    earlier: list[tuple[dict[str, Any], dict[str, Any] | None]] = []  # before each reset
    try:
        with stop_on_signals() as stop, canbus.bus_errors(bus):
            last_rx = time.monotonic()
            while not stop.is_set():
                msg = bus.recv(diag.wait_s(0.05) if diag is not None else 0.05)
                if diag is not None and diag.take(msg):
                    reset_type = diag.server.target.reset_requested
                    if reset_type is not None:  # ECUReset: the response has gone out
                        node.finish()
                        earlier.append((node.summary(), diag.summary()))
                        core = firmware_from_store(args, store,
                                                   store.load() if store else None)
                        node, diag = attach(core, bus, store, args)
                        print(f"shockbench ecu: ECUReset {reset_type:#04x}: restarted, DTC "
                              f"memory {'from ' + str(store.path) if store else 'cleared'}",
                              file=sys.stderr, flush=True)
                    continue
                if msg is not None:
                    node.on_frame(msg)
                    last_rx = time.monotonic()
                elif time.monotonic() - last_rx > IDLE_FLUSH_S:
                    node.on_idle()
            node.finish()
    except canbus.BusError as err:
        print(f"shockbench ecu: error: {err}", file=sys.stderr)
        status = 1
        if store is not None:
            node.send = lambda msg: None  # the bus is gone; still save the DTCs
            node.finish()
    finally:
        canbus.shutdown_quietly(bus)
    summary = _summed([s for s, _ in earlier] + [node.summary()])
    summary["resets"] = len(earlier)
    if diag is not None:
        summary["uds"] = _summed([u for _, u in earlier if u is not None] + [diag.summary()])
    if args.json:
        print(json.dumps(summary))
    else:
        uds = summary.get("uds")
        served = (f", UDS {uds['requests']} requests, transport errors {uds['errors'] or 'none'}"
                  if uds else "")
        print(f"shockbench ecu: stopped: {summary['ticks']} ticks, {summary['frames_in']} frames "
              f"in, {summary['frames_out']} out, errors {summary['errors'] or 'none'}{served}",
              file=sys.stderr)
    return status
