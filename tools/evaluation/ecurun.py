"""The ECU over a simulation: bus counts in, the status the ECU would broadcast out.

`run_ecu(result)` feeds `ecu.core.pipeline.EcuCore` (built by the live ECU's own
`tools.cmd_ecu.build_core`) exactly what the live node (`ecu.node.EcuNode`) would give it
for the frames `plant.frames.iter_frames(result)` puts on the bus, without encoding and
decoding the frames: per tick the four corners' int16 counts, sample_ok True, and the
speed raw value of the latest VEHICLE_SPEED frame (sent every 4th tick *after* that tick's
ACCEL frames, so tick k sees the frame of tick 4 * floor((k - 1) / 4); tick 0 sees none,
-1). RIDE_HEIGHT (when the result has ride heights) follows the same rule: tick
4 m + 1 gets the value of tick 4 m as fresh, the others none. The first
OPERATION_CYCLE frame (tick 0, after the ACCEL frames) starts the operation cycle. It
records what DAMPER_STATUS_<C> carries at the node's 100 ms cadence (tick % 20 == 0)
plus the damper DTC status bytes. `run_ecu_frames` does the same through the replay
engine's bus-free copy of the live node (the frames are really encoded, E2E protected,
decoded): the tests compare the two.

`run_ecu(..., batch=True)` runs the batch form `ecu.batch.BatchEcu` instead (numba kernel,
bit-identical to the streaming core per tick: tests/test_ecu_batch.py); same EcuTrace.
`batch_form="c"` runs the C core (`ecu.c_core.CEcu`, c/shockbench_core.h compiled here:
tests/test_c_core.py, tests/test_c_ecu_form.py). The default stays the streaming core.
"""

from __future__ import annotations

import functools
import hashlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dbc import CORNERS, codec
from plant.frames import speed_raw, ticks_per_frame

N_CORNERS = len(CORNERS)
STATUS_EVERY_TICKS = ticks_per_frame("DAMPER_STATUS_FL")  # 20: the node's status cadence
SPEED_EVERY_TICKS = ticks_per_frame("VEHICLE_SPEED")  # 4
TICK_S = 1.0 / (1000 // (codec.message("ACCEL_FL").cycle_time or 5))
CDTC = 0x08  # ISO 14229-1 confirmedDTC
HEALTH_ONE_Q15 = 1 << 15


@dataclass(frozen=True)
class EcuTrace:
    """What the ECU reported, sampled every `STATUS_EVERY_TICKS` ticks (arrays of n rows).

    `tick` (n,), `state`, `health_q15`, `confidence_halfpct` (n, 4) ints as in
    DAMPER_STATUS; `damper_dtc_status` (n, 4) the status byte of each corner's service-damper
    DTC. Row i is the status after stepping tick `tick[i]`. `sensor_dtc_confirmed` (4,)
    bool, if known: a sensor-plausibility DTC of the corner confirmed by the end of the log
    (confirmedDTC stays set for the cycle, so the end tells about the whole log);
    `load_dtc_confirmed` (4,) bool, if known: the same for the corner's load DTC;
    `amber_lamp_final`, if known: the amber lamp request after the last tick.
    """

    tick: np.ndarray
    state: np.ndarray
    health_q15: np.ndarray
    confidence_halfpct: np.ndarray
    damper_dtc_status: np.ndarray
    sensor_dtc_confirmed: np.ndarray | None = None
    load_dtc_confirmed: np.ndarray | None = None
    amber_lamp_final: bool | None = None

    @property
    def time_s(self) -> np.ndarray:
        return self.tick * TICK_S

    @property
    def confirmed(self) -> np.ndarray:
        """(n, 4) bool: service-damper DTC confirmed."""
        return (self.damper_dtc_status & CDTC) != 0

    def health(self) -> np.ndarray:
        """(n, 4) reported health as a fraction (1.0 = nominal)."""
        return self.health_q15 / HEALTH_ONE_Q15


@functools.lru_cache(maxsize=4)
def ecu_digest(calibration_file: Path | None = None, batch_form: str = "numba") -> str:
    """sha256 (12 hex) of the ECU firmware (ecu/core/*.py, or for the C form the headers
    c/*.h it compiles) and its calibration file (default ecu/calibration/default.json), as
    this process loaded them."""
    import ecu.core.pipeline as pipeline

    root = Path(pipeline.__file__).resolve().parents[1]
    default = root / "calibration" / "default.json"
    h = hashlib.sha256()
    sources = (sorted((root / "core").glob("*.py")) if batch_form != "c"
               else sorted((root.parent / "c").glob("*.h")))
    for f in sources:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    # the calibration by its content (under the default's name): a copy digests the same
    h.update(default.name.encode())
    h.update((calibration_file if calibration_file is not None else default).read_bytes())
    return h.hexdigest()[:12]


def damper_dtc_indices() -> tuple[int, ...]:
    """Index of each corner's service-damper DTC in CoreOutput.dtc_codes."""
    from ecu.core.dtc import DTC_CODES, DtcKind, dtc_code

    return tuple(DTC_CODES.index(dtc_code(DtcKind.DAMPER, c)) for c in range(N_CORNERS))


def sensor_dtc_indices() -> tuple[tuple[int, ...], ...]:
    """Per corner, the indices in CoreOutput.dtc_codes of its sensor-plausibility DTCs (the
    accelerometer kinds and the ride-height sensor's)."""
    from ecu.core.dtc import DTC_CODES, SENSOR_KINDS, DtcKind, dtc_code

    kinds = (*SENSOR_KINDS, DtcKind.RIDE_HEIGHT)
    return tuple(tuple(DTC_CODES.index(dtc_code(k, c)) for k in kinds) for c in range(N_CORNERS))


def load_dtc_indices() -> tuple[tuple[int, ...], ...]:
    """Per corner, the index in CoreOutput.dtc_codes of its load DTC (as a 1-tuple)."""
    from ecu.core.dtc import DTC_CODES, DtcKind, dtc_code

    return tuple((DTC_CODES.index(dtc_code(DtcKind.LOAD, c)),) for c in range(N_CORNERS))


def _confirmed(dtc_status: Sequence[int], groups: tuple[tuple[int, ...], ...]) -> np.ndarray:
    """(4,) bool: any DTC of each corner's index group confirmed, from one full DTC status
    vector (CoreOutput.dtc_status order; missing indices read as 0)."""
    n = len(dtc_status)
    return np.array([any(i < n and int(dtc_status[i]) & CDTC for i in idx) for idx in groups],
                    dtype=bool)


def _final_dtcs(dtc_status: Sequence[int]) -> dict[str, np.ndarray]:
    """EcuTrace's end-of-log DTC fields from the last full DTC status vector."""
    return {"sensor_dtc_confirmed": _confirmed(dtc_status, sensor_dtc_indices()),
            "load_dtc_confirmed": _confirmed(dtc_status, load_dtc_indices())}


def default_core(calibration: Any = None) -> Any:
    """The EcuCore the live `shockbench ecu` runs (fresh DTC memory); `calibration` a
    loaded ecu.core.calibration.Calibration (default: the live ECU's default file)."""
    if calibration is not None:
        from ecu.core.pipeline import EcuCore

        return EcuCore(calibration)
    from tools.replay.engine import build_core

    return build_core(None)


def load_calibration(calibration_file: Path | None = None) -> Any:
    """The ECU calibration in `calibration_file` (default: the live ECU's default file),
    loaded once: a campaign passes this one object to every run, and its worker processes
    fork after the firmware modules were imported, so every run uses the same firmware,
    calibration and plant even if the files change meanwhile. Raises
    ecu.calibration_io.CalibrationError naming the file and the problem."""
    import ecu.core.pipeline  # noqa: F401  (imported before the workers fork)
    import plant.batch  # noqa: F401  (the plant too)
    from ecu.calibration_io import load_calibration as load

    cal = load(calibration_file)
    ecu_digest(calibration_file)
    return cal


def _counts(result: Any, which: str) -> list[list[int]]:
    raw = getattr(result, which)
    missing = [c for c in CORNERS if c.lower() not in raw]
    if missing:
        raise ValueError(f"the ECU needs all four corners; result lacks {', '.join(missing)}")
    return [np.asarray(raw[c.lower()], dtype=np.int64).tolist() for c in CORNERS]


def ride_inputs(result: Any, n: int) -> tuple[np.ndarray, np.ndarray] | None:
    """(ride_height_s12, ride_fresh), each (n, 4), as the node gives them to the core for
    the RIDE_HEIGHT frames of `result` (see the module docstring), or None when the result
    has no ride-height sensors. A corner without one (a quarter-car run) is never fresh."""
    raw = getattr(result, "ride_raw", None) or {}
    if not raw:
        return None
    from ecu.io import RIDE_RAW_LIMITS

    lo, hi = RIDE_RAW_LIMITS  # the node's rule: a value at a limit is never fresh
    every = ticks_per_frame("RIDE_HEIGHT")
    ride = np.zeros((n, N_CORNERS), dtype=np.int64)
    fresh = np.zeros((n, N_CORNERS), dtype=np.bool_)
    for c, name in enumerate(CORNERS):
        r = raw.get(name.lower())
        if r is None:
            continue
        r = np.asarray(r, dtype=np.int64)
        if r.shape[0] != n:
            raise ValueError(f"ride_raw[{name.lower()}] has {r.shape[0]} ticks, expected {n}")
        sent = np.arange(0, n - 1, every)
        ride[sent + 1, c] = r[sent]
        fresh[sent + 1, c] = (r[sent] > lo) & (r[sent] < hi)
    return ride, fresh


def run_ecu(result: Any, core: Any = None,
            on_status: Callable[[int, Any], None] | None = None,
            batch: bool = False, batch_form: str = "numba") -> EcuTrace:
    """Step the ECU over every tick of `result` (a plant.sim.SimResult or anything with
    `body_raw`, `wheel_raw`, `speed_kph`); returns the status trace (see module docstring).

    `batch=True`: a bit-identical batch form, `batch_form` "numba" (`ecu.batch.BatchEcu`)
    or "c" (`ecu.c_core.CEcu`); `core` (default: the live ECU's) must not have stepped yet,
    and is only read (calibration, DTC memory), not advanced."""
    from ecu.core.pipeline import CoreInput

    core = core if core is not None else default_core()
    if batch:
        return _run_ecu_batch(result, core, on_status, batch_form)
    body = _counts(result, "body_raw")
    wheel = _counts(result, "wheel_raw")
    speed_kph = np.asarray(result.speed_kph, dtype=float).tolist()
    n = len(speed_kph)
    dtc_idx = damper_dtc_indices()
    ok = (True, True, True, True)
    b0, b1, b2, b3 = body
    w0, w1, w2, w3 = wheel
    rows_tick: list[int] = []
    rows: list[tuple[int, ...]] = []
    speed = -1
    step = core.step
    rides = ride_inputs(result, n)
    no_ride = ((0, 0, 0, 0), (False, False, False, False))
    ride_rows = no_ride
    for k in range(n):
        if rides is not None:
            ride_rows = (tuple(int(v) for v in rides[0][k]),  # type: ignore[assignment]
                         tuple(bool(v) for v in rides[1][k]))
        out = step(CoreInput(k, (b0[k], b1[k], b2[k], b3[k]), (w0[k], w1[k], w2[k], w3[k]),
                             ok, speed, *ride_rows))
        if k % SPEED_EVERY_TICKS == 0:  # this tick's VEHICLE_SPEED frame follows its ACCELs
            speed = speed_raw(speed_kph[k])
        if k == 0:  # the first OPERATION_CYCLE frame (IGNITION on) follows tick 0
            core.start_operation_cycle()
        if k % STATUS_EVERY_TICKS == 0:
            rows_tick.append(k)
            rows.append(_row(out, dtc_idx))
            if on_status is not None:
                on_status(k, out)
    if not n:
        return _trace(rows_tick, rows, {}, None)
    return _trace(rows_tick, rows, _final_dtcs(out.dtc_status), bool(out.amber_lamp))


def _run_ecu_batch(result: Any, core: Any, on_status: Callable[[int, Any], None] | None,
                   batch_form: str = "numba") -> EcuTrace:
    from ecu.batch import BatchEcu
    from ecu.core.dtc import DTC_CODES
    from ecu.core.pipeline import CoreOutput, CornerStatus

    body = np.asarray(_counts(result, "body_raw"), dtype=np.int64).T
    wheel = np.asarray(_counts(result, "wheel_raw"), dtype=np.int64).T
    n = len(np.asarray(result.speed_kph))
    if body.shape[0] != n or wheel.shape[0] != n:
        raise ValueError(f"counts have {body.shape[0]} ticks, speed_kph {n}")
    rides = ride_inputs(result, n)
    if batch_form == "numba":
        ecu: Any = BatchEcu.from_core(core)
    elif batch_form == "c":
        from ecu.c_core import CEcu

        ecu = CEcu.from_core(core)
    else:
        raise ValueError(f"batch_form must be 'numba' or 'c', got {batch_form!r}")
    out = ecu.run(body, wheel, None, cycle_start_after=(0,),
                  ride_height_s12=None if rides is None else rides[0],
                  ride_fresh=None if rides is None else rides[1])
    rows_tick = list(range(0, n, STATUS_EVERY_TICKS))
    dtc_idx = list(damper_dtc_indices())
    if on_status is not None:
        for k in rows_tick:
            corners = tuple(CornerStatus(int(out.state[k, c]), int(out.health_q15[k, c]),
                                         int(out.confidence_halfpct[k, c]),
                                         int(out.saturation_count[k, c]),
                                         int(out.vrel_rms_q6_mmps[k, c])) for c in range(4))
            on_status(k, CoreOutput(corners, DTC_CODES,  # type: ignore[arg-type]
                                    tuple(int(v) for v in out.dtc_status[k]),
                                    bool(out.amber_lamp[k])))
    t = np.array(rows_tick, dtype=np.int64)
    return EcuTrace(tick=t, state=out.state[t], health_q15=out.health_q15[t],
                    confidence_halfpct=out.confidence_halfpct[t],
                    damper_dtc_status=out.dtc_status[t][:, dtc_idx],
                    **(_final_dtcs(out.dtc_status[-1]) if n else {}),
                    amber_lamp_final=bool(out.amber_lamp[-1]) if n else None)


def _row(out: Any, dtc_idx: Sequence[int]) -> tuple[int, ...]:
    cs = out.corners
    st = out.dtc_status
    return (cs[0].state, cs[1].state, cs[2].state, cs[3].state,
            cs[0].health_q15, cs[1].health_q15, cs[2].health_q15, cs[3].health_q15,
            cs[0].confidence_halfpct, cs[1].confidence_halfpct, cs[2].confidence_halfpct,
            cs[3].confidence_halfpct,
            st[dtc_idx[0]], st[dtc_idx[1]], st[dtc_idx[2]], st[dtc_idx[3]])


def _trace(ticks: list[int], rows: list[tuple[int, ...]], final_dtcs: dict[str, np.ndarray],
           amber_lamp_final: bool | None) -> EcuTrace:
    a = np.array(rows, dtype=np.int64).reshape(-1, 4 * N_CORNERS)
    return EcuTrace(tick=np.array(ticks, dtype=np.int64), state=a[:, 0:4],
                    health_q15=a[:, 4:8], confidence_halfpct=a[:, 8:12],
                    damper_dtc_status=a[:, 12:16], **final_dtcs,
                    amber_lamp_final=amber_lamp_final)


def run_ecu_frames(result: Any, core: Any = None) -> EcuTrace:
    """The same trace from real frames: plant.frames.iter_frames -> the replay engine's
    bus-free live node (E2E, tick alignment, speed and cycle handling all from ecu.node) ->
    the DAMPER_STATUS_<C> and DTC_REPORT frames it sends, decoded."""
    from plant.frames import iter_frames
    from tools.replay.engine import Replayer

    replayer = Replayer(core if core is not None else default_core(), keep_outputs=True)
    replayer.feed_all(iter_frames(result))
    outputs = list(replayer.result.outputs)  # before finish() appends its final report
    status_ids = {codec.message(f"DAMPER_STATUS_{c}").frame_id: i for i, c in enumerate(CORNERS)}
    dtc_id = codec.message("DTC_REPORT").frame_id
    dtc_idx = damper_dtc_indices()
    dtc_now = [0] * N_CORNERS
    final_now: dict[int, int] = {}  # DTC index -> last reported status (the others)
    lamp: bool | None = None  # AMBER_LAMP of the last DTC_REPORT
    by_time: dict[float, list[int]] = {}  # sample time -> 16-int row being filled
    order: list[float] = []
    for msg in outputs:
        sig = codec.decode(msg, check_crc=False).signals
        row = by_time.get(msg.timestamp)
        if msg.arbitration_id in status_ids:
            if row is None:
                row = by_time[msg.timestamp] = [0] * (4 * N_CORNERS)
                order.append(msg.timestamp)
            c = status_ids[msg.arbitration_id]
            row[c], row[4 + c], row[8 + c] = sig["STATE"], sig["HEALTH"], sig["CONFIDENCE"]
        elif msg.arbitration_id == dtc_id:
            lamp = bool(sig["AMBER_LAMP"])
            if sig["DTC_INDEX"] in dtc_idx:
                dtc_now[dtc_idx.index(sig["DTC_INDEX"])] = sig["DTC_STATUS"]
            else:
                final_now[int(sig["DTC_INDEX"])] = int(sig["DTC_STATUS"])
        if row is not None:
            row[12:16] = dtc_now
    ticks = [int(round(t / TICK_S)) for t in order]
    status = [final_now.get(i, 0) for i in range(max(final_now, default=-1) + 1)]
    return _trace(ticks, [tuple(by_time[t]) for t in order], _final_dtcs(status), lamp)
