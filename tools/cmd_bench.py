"""`shockbench bench`: the whole bench in one command, each part its own OS process.

Starts the bus server (`shockbench bus`, unless a bus is configured or already served), the
ECU (`shockbench ecu`), the dashboard (`shockbench dash`) and the plant (`shockbench plant`)
for one scenario; when the plant has finished and the ECU's frames have gone quiet it stops
the rest and prints a summary built from what it heard on the bus itself (DAMPER_STATUS_<C>,
DTC_REPORT). Ctrl-C, SIGTERM or a child that fails stop every child, with a message and a
non-zero exit. Child output goes to log files in a run directory (printed on failure).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any, NamedTuple

import can

from dbc import CORNERS, codec
from dbc import bus as canbus
from tools.cli import CliError
from tools.cmd_simulate import add_scenario_arguments, scenario_from_args
from tools.dashboard.dtc import dtc_text
from tools.signals import stop_on_signals

QUIET_S = 1.5  # ECU output silent this long after the plant ended: the run is over
READY_TIMEOUT_S = 30.0
CONFIRMED_DTC = 0x08  # ISO 14229-1 status bit 3, confirmedDTC
LISTEN_FILTERS = [
    {"can_id": codec.message("DAMPER_STATUS_FL").frame_id, "can_mask": 0x7FC, "extended": False},
    {"can_id": codec.message("DTC_REPORT").frame_id, "can_mask": 0x7FF, "extended": False},
]
# `python -m tools.cli` would run cli.py as __main__, a second copy whose CliError the
# subcommands do not raise; import it instead.
SHOCKBENCH_CMD = [sys.executable, "-c", "import sys; from tools.cli import main; sys.exit(main())"]
# Demo defaults: full vehicle, road C, 80 km/h, FL at 70 %; 120 s of driving at 10x takes
# ~15 s on two cores (benchmarks/bench_bus.py: the loopback bus carries ~14k frames/s to three
# receivers, the bench needs 860 per unit of speedup).
BENCH_DEFAULTS = {"road": "C", "speed_kph": 80.0, "duration_s": 120.0, "health": "FL=0.7"}
DEFAULT_SPEEDUP = 10.0


def add_subparser(subparsers: Any) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "bench", help="run bus, plant, ECU and dashboard together (the demo)",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_scenario_arguments(parser)
    parser.set_defaults(**BENCH_DEFAULTS)
    parser.add_argument("--speedup", type=float, default=DEFAULT_SPEEDUP, metavar="X",
                        help=f"plant speed, times real time (default {DEFAULT_SPEEDUP:g})")
    parser.add_argument("--no-dash", action="store_true", help="do not start the dashboard")
    parser.add_argument("--plain", action="store_true", help="dashboard in --plain mode")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument("--calibration", type=Path, default=None, metavar="JSON",
                        help="ECU calibration (passed to `shockbench ecu`)")
    parser.add_argument("--dtc-store", type=Path, default=None, metavar="FILE",
                        help="ECU DTC memory file (default: a fresh one in the run directory)")
    parser.add_argument("--ecu-firmware", choices=("python", "c"), default="python",
                        help="the ECU's firmware (passed to `shockbench ecu --firmware`): "
                        "python (default) or c, the C of c/ compiled here")
    parser.add_argument("--run-dir", type=Path, default=None, metavar="DIR",
                        help="keep child logs here (default: a temporary directory)")
    parser.add_argument("--timeout-s", type=float, default=None, metavar="S",
                        help="give up after S s of wall time (default: 3 x the paced run + 60)")
    canbus.add_bus_arguments(parser)
    parser.set_defaults(run=run)
    return parser


# ---- the bench's own listener -----------------------------------------------------------

class CornerView(NamedTuple):
    state: int
    health_q15: int
    confidence_halfpct: int


class BusListener(can.Listener):
    """Latest DAMPER_STATUS per corner and DTC_REPORT per DTC index, as heard on the bus."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.corners: dict[str, CornerView] = {}
        self.dtcs: dict[int, tuple[int, int]] = {}  # index -> (code, status)
        self.dtc_total: int | None = None
        self.amber_lamp = False
        self.frames = 0
        self.bad_frames = 0
        self.last_rx = 0.0
        self.error: str | None = None

    def on_message_received(self, msg: can.Message) -> None:
        try:
            decoded = codec.decode(msg)
        except codec.FrameError:
            self.bad_frames += 1
            return
        s = decoded.signals
        with self.lock:
            self.frames += 1
            self.last_rx = time.monotonic()
            if decoded.name.startswith("DAMPER_STATUS_"):
                corner = decoded.name.rsplit("_", 1)[1]
                self.corners[corner] = CornerView(s["STATE"], s["HEALTH"], s["CONFIDENCE"])
            elif decoded.name == "DTC_REPORT":
                self.dtcs[s["DTC_INDEX"]] = (s["DTC_CODE"], s["DTC_STATUS"])
                self.dtc_total = s["DTC_TOTAL"]
                self.amber_lamp = bool(s["AMBER_LAMP"])

    def on_error(self, exc: Exception) -> None:
        self.error = str(exc) or type(exc).__name__

    def summary(self) -> dict[str, Any]:
        state_names = codec.damper_state_names()
        damper_codes = _damper_dtc_codes()
        with self.lock:
            by_code = {code: status for code, status in self.dtcs.values()}
            corners = {}
            for i, c in enumerate(CORNERS):
                view = self.corners.get(c)
                status = by_code.get(damper_codes[i]) if damper_codes else None
                corners[c] = {
                    "health_pct": round(view.health_q15 * 100 / 32768, 1) if view else None,
                    "state": str(state_names.get(view.state, view.state)) if view else None,
                    "confidence_pct": view.confidence_halfpct / 2 if view else None,
                    "service_damper": bool(status is not None and status & CONFIRMED_DTC),
                }
            failed = [{"index": i, "dtc": dtc_text(code), "status": status}
                      for i, (code, status) in sorted(self.dtcs.items()) if status & 0x09]
            return {"corners": corners, "amber_lamp": self.amber_lamp, "dtcs_failed": failed,
                    "dtc_total": self.dtc_total, "ecu_frames": self.frames}


def _damper_dtc_codes() -> tuple[int, ...] | None:
    """The service-damper DTC of each corner, from the ECU's published DTC table."""
    try:
        from ecu.core.dtc import DtcKind, dtc_code
    except ImportError:
        return None
    return tuple(dtc_code(DtcKind.DAMPER, i) for i in range(len(CORNERS)))



# ---- children ---------------------------------------------------------------------------

class Child:
    """One `shockbench <command>` child process with its log file."""

    def __init__(self, name: str, argv: list[str], run_dir: Path, env: dict[str, str],
                 stdout_to_terminal: bool = False) -> None:
        self.name = name
        self.log_path = run_dir / f"{name}.log"
        self.log = self.log_path.open("w")
        self.proc = subprocess.Popen(
            [*SHOCKBENCH_CMD, *argv],
            stdout=None if stdout_to_terminal else self.log, stderr=self.log,
            stdin=subprocess.DEVNULL, env=env, cwd=Path(__file__).resolve().parents[1],
            start_new_session=True,  # the bench decides when children stop
        )

    def poll(self) -> int | None:
        return self.proc.poll()

    def log_text(self) -> str:
        self.log.flush()
        try:
            return self.log_path.read_text()
        except OSError:
            return ""

    def wait_for_line(self, marker: str, timeout_s: float, stop: threading.Event) -> None:
        deadline = time.monotonic() + timeout_s
        while marker not in self.log_text():
            if stop.is_set():
                raise Interrupted()
            if self.poll() is not None:
                raise ChildFailed(self, f"exited with code {self.proc.returncode} while starting")
            if time.monotonic() > deadline:
                raise ChildFailed(self, f"not ready after {timeout_s:g} s")
            time.sleep(0.05)

    def stop(self, timeout_s: float = 10.0) -> int | None:
        """SIGTERM, then SIGKILL after timeout_s; returns the exit code."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        self.log.close()
        return self.proc.returncode

    def tail(self, lines: int = 8) -> str:
        text = self.log_text().strip().splitlines()[-lines:]
        return "\n".join(f"  [{self.name}] {line}" for line in text)


class Interrupted(Exception):
    pass


class ChildFailed(Exception):
    def __init__(self, child: Child, what: str) -> None:
        super().__init__(f"{child.name} {what}")
        self.child = child


def _scenario_argv(args: argparse.Namespace) -> list[str]:
    probe = argparse.ArgumentParser(add_help=False)
    add_scenario_arguments(probe)
    argv: list[str] = []
    for action in probe._actions:
        value = getattr(args, action.dest, None)
        if isinstance(action, argparse._StoreTrueAction):
            if value:
                argv.append(action.option_strings[0])
        elif isinstance(action, argparse._AppendAction):
            for item in value or ():
                argv += [action.option_strings[0], str(item)]
        elif value is not None and value != "":
            argv += [action.option_strings[0], str(value)]
    return argv


def _child_env(config: dict[str, Any]) -> dict[str, str]:
    """python-can's own environment variables carry the bus to every child."""
    env = dict(os.environ)
    env["CAN_INTERFACE"] = str(config["interface"])
    env["CAN_CHANNEL"] = str(config["channel"])
    rest = {k: v for k, v in config.items() if k not in ("interface", "channel")
            and isinstance(v, (str, int, float, bool))}
    if "bitrate" in rest:
        env["CAN_BITRATE"] = str(rest.pop("bitrate"))
    env["CAN_CONFIG"] = json.dumps(rest)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def say(text: str) -> None:
    print(f"shockbench bench: {text}", file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> int:
    if not args.speedup > 0:
        raise CliError(f"--speedup {args.speedup:g} must be > 0 for the bench")
    scenario = scenario_from_args(args)  # validates the scenario before anything starts
    try:
        config = canbus.resolve_config(args)
    except canbus.BusError as err:
        raise CliError(str(err)) from None
    # the children run in the repo root: hand them the paths as the user meant them
    if args.calibration is not None:
        if not args.calibration.is_file():
            raise CliError(f"--calibration {args.calibration}: no such file")
        args.calibration = args.calibration.resolve()
    if args.dtc_store is not None:
        args.dtc_store = args.dtc_store.resolve()
    if args.run_dir is not None:
        args.run_dir = args.run_dir.resolve()
    paced_s = scenario.duration_s / args.speedup
    timeout_s = args.timeout_s if args.timeout_s is not None else 3 * paced_s + 60
    run_dir = args.run_dir or Path(tempfile.mkdtemp(prefix="shockbench-bench-"))
    run_dir.mkdir(parents=True, exist_ok=True)
    env = _child_env(config)
    children: list[Child] = []
    bus: can.BusABC | None = None
    notifier: can.Notifier | None = None
    listener = BusListener()
    uds_readback: dict[str, Any] = {}
    status = 0
    t0 = time.monotonic()
    try:
        with stop_on_signals() as stop:
            port = canbus.loopback_port(config)
            if port is not None and not canbus.is_listening(port):
                children.append(Child("bus", ["bus", "--port", str(port)], run_dir, env))
                children[-1].wait_for_line("serving", READY_TIMEOUT_S, stop)
            try:
                bus = canbus.open_bus(args, autostart=False, can_filters=LISTEN_FILTERS)
            except canbus.BusError as err:
                raise CliError(str(err)) from None
            notifier = can.Notifier(bus, [listener], timeout=0.1)
            ecu_argv = ["ecu", "--dtc-store", str(args.dtc_store or run_dir / "dtc.json")]
            if args.calibration is not None:
                ecu_argv += ["--calibration", str(args.calibration)]
            if args.ecu_firmware != "python":
                ecu_argv += ["--firmware", args.ecu_firmware]
            children.append(Child("ecu", ecu_argv, run_dir, env))
            children[-1].wait_for_line("running on", READY_TIMEOUT_S, stop)
            if not args.no_dash:
                dash_argv = ["dash"] + (["--plain"] if args.plain else [])
                # rates and bus load per second of bus time
                dash_argv += ["--time-scale", str(args.speedup)]
                children.append(Child("dash", dash_argv, run_dir, env,
                                      stdout_to_terminal=not args.json))
                time.sleep(1.0)  # let it connect before the first frame
            plant = Child("plant", ["plant", *_scenario_argv(args), "--speedup",
                                    str(args.speedup)], run_dir, env)
            children.append(plant)
            say(f"{scenario.duration_s:g} s of road {scenario.road_class} at speedup "
                f"{args.speedup:g}; logs in {run_dir}")
            plant_done_at: float | None = None
            while not stop.is_set():
                for child in children:
                    code = child.poll()
                    if code is not None and (child is not plant or code != 0):
                        raise ChildFailed(child, f"exited with code {code}")
                if listener.error:
                    raise CliError(f"the bench's bus listener lost the bus: {listener.error}")
                now = time.monotonic()
                if plant_done_at is None and plant.poll() == 0:
                    plant_done_at = now
                if plant_done_at is not None and now - max(listener.last_rx,
                                                            plant_done_at) > QUIET_S:
                    break
                if now - t0 > timeout_s:
                    raise CliError(f"bench did not finish within {timeout_s:g} s")
                stop.wait(0.1)
            if stop.is_set():
                say("interrupted: stopping all children")
                status = 130
            else:
                uds_readback = _read_dtcs_over_uds(args)
                ecu = next(c for c in children if c.name == "ecu")
                if ecu.stop() != 0:
                    raise ChildFailed(ecu, f"exited with code {ecu.proc.returncode} on stop")
                time.sleep(0.3)  # the ECU's final report reaches the listener
    except ChildFailed as err:
        say(f"{err}; stopping all children\n{err.child.tail()}")
        status = 1
    except Interrupted:
        say("interrupted: stopping all children")
        status = 130
    finally:
        if notifier is not None:
            notifier.stop()
        canbus.shutdown_quietly(bus)
        for child in reversed(children):  # plant, dash, ecu, bus
            child.stop()
    if status != 0:
        return status
    summary = listener.summary()
    summary["uds"] = uds_readback
    summary["ecu_firmware"] = args.ecu_firmware
    summary["scenario"] = {"road": scenario.road_class, "speed_kph": scenario.speed_kph,
                           "speed_profile": scenario.speed_profile,
                           "duration_s": scenario.duration_s,
                           "health": dict(zip(CORNERS, scenario.health, strict=True)),
                           "speedup": args.speedup}
    summary["wall_s"] = round(time.monotonic() - t0, 2)
    if args.run_dir is None:
        shutil.rmtree(run_dir, ignore_errors=True)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(format_summary(summary))
    return 0


def _read_dtcs_over_uds(args: argparse.Namespace) -> dict[str, Any]:
    """The failed DTCs as a tester reads them from the ECU over UDS (0x19 0x02, mask 0x09:
    testFailed or confirmedDTC, as `dtcs_failed`), each with its first freeze frame (0x19
    0x04 record 0x01, as `first_failed`; None if none is stored), or the reason it could
    not."""
    import udsoncan.exceptions

    from tools.diag_client import connect

    try:
        bus = canbus.open_bus(args, autostart=False)
    except canbus.BusError as err:
        return {"error": str(err)}
    try:
        with connect(bus) as tester:
            records = [tester.with_freeze_frames(r) for r in tester.dtcs(0x09)]
    except (udsoncan.exceptions.TimeoutException,
            udsoncan.exceptions.NegativeResponseException,
            udsoncan.exceptions.InvalidResponseException,
            udsoncan.exceptions.UnexpectedResponseException) as err:
        return {"error": f"{type(err).__name__}: {err}"}
    finally:
        canbus.shutdown_quietly(bus)
    out = []
    for r in records:
        first = [f.as_dict() for f in r.freeze_frames or () if f.record == 0x01]
        out.append({"dtc": dtc_text(r.code), "status": r.status,
                    "first_failed": first[0] if first else None})
    return {"dtcs_failed": out}


def format_summary(summary: dict[str, Any]) -> str:
    lines = [f"{'corner':<6} {'health %':>8} {'state':<22} service damper"]
    for c, v in summary["corners"].items():
        health = f"{v['health_pct']:.1f}" if v["health_pct"] is not None else "-"
        lines.append(f"{c:<6} {health:>8} {v['state'] or 'no status heard':<22} "
                     f"{'YES' if v['service_damper'] else 'no'}")
    lamp = "ON" if summary["amber_lamp"] else "off"
    lines.append(f"amber lamp {lamp}; failed DTCs: "
                 + (", ".join(d["dtc"] for d in summary["dtcs_failed"]) or "none")
                 + f"; {summary['wall_s']} s wall")
    uds = summary.get("uds") or {}
    if "dtcs_failed" in uds:
        lines.append("read over UDS (shockbench diag dtcs --freeze-frames): "
                     + (", ".join(f"{d['dtc']} {d['status']:#04x}" for d in uds["dtcs_failed"])
                        or "no failed DTC"))
        for d in uds["dtcs_failed"]:
            f = d.get("first_failed")
            if f:
                speed = "-" if f["speed_kph"] is None else f"{f['speed_kph']:.1f}"
                lines.append(f"  {d['dtc']} first failed {f['time_in_cycle_s']:.1f} s into "
                             f"operation cycle {f['operation_cycle']} at {speed} km/h: "
                             f"{f['state']}, health {f['health']:.3f}")
    elif "error" in uds:
        lines.append(f"UDS read-back failed: {uds['error']}")
    return "\n".join(lines)
