"""UDS round trips between udsoncan's client (tools/diag_client.py) and the ECU's server.

    python benchmarks/bench_uds.py [--requests 200] [--loopback | --attach]

Default: the ECU's node, core and UDS endpoint in one process, in a thread that runs the
receive loop of tools/cmd_ecu.py, and the tester in the main thread, on python-can's
virtual bus. --loopback: `shockbench bus` and `shockbench ecu --no-persist` as processes
on the loopback bus, the tester here. --attach: an ECU already running on the configured
bus (e.g. inside `shockbench bench`), to measure it under load. Per request kind, the
median and p99 wall time of the client call (request out, response parsed), in ms:
TesterPresent (single frames), ReadDTCInformation 0x02 (one DTC), 0x0A (44 DTCs, a
179-byte response in 26 frames after a flow control), ReadDataByIdentifier of a corner's
status (after one at-rest tick; not with --loopback, whose ECU gets no sample), and in one
process also 0x04 with both freeze frames of the FL damper DTC stored (an 80-byte
response in 12 frames).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import can

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def _measure(calls: dict[str, Callable[[], object]], n: int) -> None:
    for name, call in calls.items():
        call()  # warm-up
        times = []
        for _ in range(n):
            t0 = time.perf_counter()
            call()
            times.append(time.perf_counter() - t0)
        times.sort()
        p99 = times[min(len(times) - 1, int(0.99 * len(times)))]
        print(f"{name:<40} median {1e3 * statistics.median(times):6.2f} ms   "
              f"p99 {1e3 * p99:6.2f} ms   ({n} requests)")


def _calls(t: object) -> dict[str, Callable[[], object]]:
    from tools.diag_client import Tester

    assert isinstance(t, Tester)
    return {
        "TesterPresent 3E 00": t.client.tester_present,
        "ReadDTCInformation 19 02 (mask 0x08)": lambda: t.dtcs(0x08),
        "ReadDTCInformation 19 0A (44 DTCs)": t.client.get_supported_dtc,
        "ReadDataByIdentifier 22 FD 00": lambda: t.corner_status(0),
    }


def in_process(n: int) -> None:
    from ecu.calibration_io import load_calibration
    from ecu.core.pipeline import CoreInput, EcuCore
    from ecu.diagnostics import NodeDiagnostics
    from ecu.node import EcuNode
    from ecu.uds_server import UdsServer
    from ecu.uds_transport import UdsEndpoint
    from tools.diag_client import connect

    core = EcuCore(load_calibration())
    ecu_bus = can.Bus(interface="virtual", channel="bench-uds")
    node = EcuNode(core, ecu_bus.send)
    rest = (2048,) * 4
    node.last_output = core.step(CoreInput(0, rest, rest, (True,) * 4, -1))
    for _ in range(2):  # a first and a latest freeze frame of FL's damper DTC (index 0)
        core.freeze.capture(0, (6400, 3, 20000, 190, 1500, 580, 560, 100, 1, 2048, 2048, 0))
    endpoint = UdsEndpoint(UdsServer(NodeDiagnostics(node, core), time.monotonic),
                           ecu_bus.send)
    stop = threading.Event()

    def loop() -> None:  # tools/cmd_ecu.py's receive loop, UDS part
        while not stop.is_set():
            endpoint.take(ecu_bus.recv(endpoint.wait_s(0.05)))

    thread = threading.Thread(target=loop, daemon=True)
    thread.start()
    tester_bus = can.Bus(interface="virtual", channel="bench-uds")
    try:
        with connect(tester_bus) as t:
            from ecu.core.dtc import DTC_CODES
            from tools.diag_client import DtcRecord

            fl = DtcRecord(DTC_CODES[0], 0)  # C1A00-92, the FL damper
            calls = _calls(t)
            calls["ReadDTCInformation 19 04 FF (2 records)"] = lambda: t.with_freeze_frames(fl)
            _measure(calls, n)
    finally:
        stop.set()
        thread.join(5)
        tester_bus.shutdown()
        ecu_bus.shutdown()


def loopback(n: int) -> None:
    import os

    from dbc import bus as canbus
    from tools.cmd_bench import SHOCKBENCH_CMD
    from tools.diag_client import connect

    port = canbus.free_port()
    env = dict(os.environ, CAN_INTERFACE="remote", CAN_CHANNEL=canbus.default_url(port))
    procs = [subprocess.Popen([*SHOCKBENCH_CMD, "bus", "--port", str(port)], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        canbus.wait_listening(port, 20)
        procs.append(subprocess.Popen([*SHOCKBENCH_CMD, "ecu", "--no-persist"], env=env,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                      text=True))
        os.environ.update(CAN_INTERFACE="remote", CAN_CHANNEL=canbus.default_url(port))
        bus = canbus.open_bus(None, autostart=False)
        try:
            with connect(bus, timeout_s=5.0) as t:
                deadline = time.monotonic() + 30
                while True:  # the ECU process is up once it answers
                    try:
                        t.client.tester_present()
                        break
                    except Exception:
                        if time.monotonic() > deadline:
                            raise
                calls = _calls(t)
                del calls["ReadDataByIdentifier 22 FD 00"]  # no sample on this bus
                _measure(calls, n)
        finally:
            canbus.shutdown_quietly(bus)
    finally:
        for p in reversed(procs):
            p.terminate()
            p.wait(10)


def attach(n: int) -> None:
    from dbc import bus as canbus
    from tools.diag_client import connect

    bus = canbus.open_bus(None, autostart=False)
    try:
        with connect(bus, timeout_s=5.0) as t:
            _measure(_calls(t), n)
    finally:
        canbus.shutdown_quietly(bus)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--requests", type=int, default=200)
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--loopback", action="store_true")
    where.add_argument("--attach", action="store_true")
    args = parser.parse_args()
    (loopback if args.loopback else attach if args.attach else in_process)(args.requests)
    return 0


if __name__ == "__main__":
    sys.exit(main())
