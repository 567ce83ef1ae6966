"""The C core (c/shockbench_core.h) as an ECU form for evaluation and replay.

`CEcu(calibration).run(...)` has `ecu.batch.BatchEcu.run`'s interface and output
(`BatchOutput`): it compiles c/*.h with the calibration's header (`ecu.calibration_c`) and
a small C loop into a shared library with the machine's C compiler (cc, gcc or clang;
`-std=c99 -O2`), cached under ``$XDG_CACHE_HOME/shockbench/c_core`` (default
``~/.cache``) by the hash of the sources, the calibration and the compiler, and steps a
block of ticks per call through ctypes. It is the firmware a C port starts from, run on
the same inputs as the Python core: tests/test_c_core.py compares it state for state with
`EcuCore`, tests/test_c_ecu_form.py output for output with `BatchEcu`.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from ecu.batch import BatchOutput, check_inputs
from ecu.calibration_c import calibration_to_c_header
from ecu.core.calibration import Calibration
from ecu.core.dtc import N_DTC
from ecu.core.pipeline import EcuCore

C_DIR = Path(__file__).resolve().parents[1] / "c"
HEADERS = ("shockbench_fixmath.h", "shockbench_linsolve.h", "shockbench_dtc.h",
           "shockbench_estimator.h", "shockbench_core.h")
NODE_HEADERS = ("shockbench_e2e.h", "shockbench_node.h")

_LOOP_C = r"""
#include <stdint.h>
#include "shockbench_calibration.h"
#include "shockbench_core.h"

unsigned long sb_lib_core_size(void) { return (unsigned long)sizeof(sb_core_t); }

int sb_lib_init(sb_core_t *core) { return sb_core_init(core, &SHOCKBENCH_CALIBRATION, 0); }

void sb_lib_start_operation_cycle(sb_core_t *core) { sb_core_start_operation_cycle(core); }

/* n ticks; inputs (n, 4) row-major except speed (n); an operation cycle starts after the
   step of each tick whose cycle_after[k] is set; outputs (n, 4), dtc (n, N_DTC), lamp (n). */
void sb_lib_run(sb_core_t *core, long n, const int16_t *body, const int16_t *wheel,
                const uint8_t *ok, const int32_t *speed, const int16_t *ride,
                const uint8_t *fresh, const uint8_t *cycle_after, uint8_t *state,
                uint16_t *health, uint8_t *conf, uint8_t *sat, uint16_t *vrel, uint8_t *dtc,
                uint8_t *lamp) {
    long k;
    int c, i;
    for (k = 0; k < n; k++) {
        sb_core_step(core, body + 4 * k, wheel + 4 * k, ok + 4 * k, speed[k], ride + 4 * k,
                     fresh + 4 * k);
        for (c = 0; c < 4; c++) {
            const sb_corner_status_t *s = &core->corners[c];
            state[4 * k + c] = s->state;
            health[4 * k + c] = s->health_q15;
            conf[4 * k + c] = s->confidence_halfpct;
            sat[4 * k + c] = s->saturation_count;
            vrel[4 * k + c] = s->vrel_rms_q6_mmps;
        }
        for (i = 0; i < SB_N_DTC; i++) dtc[(long)SB_N_DTC * k + i] = core->dtc.status_u8[i];
        lamp[k] = core->amber_lamp;
        if (cycle_after[k]) sb_core_start_operation_cycle(core);
    }
}
"""


class CCoreError(RuntimeError):
    """The C core cannot be built or run here (no compiler, headers missing, a refused
    calibration); the message says which."""


def _compiler() -> str:
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if not cc:
        raise CCoreError("the C core needs a C compiler (cc, gcc or clang) on PATH, or CC set")
    return cc


def _cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "shockbench" / "c_core"


def build_library(calibration: Calibration, node: bool = False) -> Path:
    """The shared library of the C core (node=True: of the node around it, `ecu.c_node`) with
    `calibration` compiled in (built once, then taken from the cache; the build goes to a
    temporary name and is renamed into place)."""
    headers = HEADERS + (NODE_HEADERS if node else ())
    missing = [h for h in headers if not (C_DIR / h).is_file()]
    if missing:
        raise CCoreError(f"the C headers {', '.join(missing)} are not in {C_DIR}: the C core "
                         "needs the Shockbench source tree (pip install -e)")
    cc = _compiler()
    sources = {"shockbench_calibration.h": calibration_to_c_header(calibration)}
    if node:
        from dbc.c_source import c_sources
        from ecu.c_node import NODE_LOOP_C

        sources.update(c_sources())
        sources["loop.c"] = NODE_LOOP_C
    else:
        sources["loop.c"] = _LOOP_C
    digest = hashlib.sha256()
    for part in (cc, *sources.values(), *((C_DIR / h).read_text() for h in headers)):
        digest.update(part.encode())
        digest.update(b"\0")
    kind = "node" if node else "core"
    lib = _cache_dir() / f"libshockbench_{kind}_{digest.hexdigest()[:16]}.so"
    if lib.is_file():
        return lib
    try:
        lib.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise CCoreError(f"cannot create the C core's cache {lib.parent}: {err.strerror or err} "
                         "(set XDG_CACHE_HOME to a writable directory)") from None
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        for name, text in sources.items():
            (t / name).write_text(text)
        out = t / "lib.so"
        try:
            build = subprocess.run([cc, "-std=c99", "-O2", "-shared", "-fPIC", "-I",
                                    str(C_DIR), "-I", str(t), "-o", str(out),
                                    str(t / "loop.c")], capture_output=True, text=True)
        except OSError as err:
            raise CCoreError(f"the C compiler {cc} could not be run: {err}") from None
        if build.returncode != 0:
            raise CCoreError(f"building the C {kind} with {cc} failed: "
                             f"{build.stderr.strip()[:600]}")
        partial = lib.with_suffix(f".{os.getpid()}.part")
        try:
            shutil.copyfile(out, partial)
            os.replace(partial, lib)
        except OSError as err:
            raise CCoreError(f"cannot write the C core to {lib}: {err.strerror or err}") from None
    return lib


_U8 = np.ctypeslib.ndpointer(dtype=np.uint8, flags="C_CONTIGUOUS")
_U16 = np.ctypeslib.ndpointer(dtype=np.uint16, flags="C_CONTIGUOUS")
_I16 = np.ctypeslib.ndpointer(dtype=np.int16, flags="C_CONTIGUOUS")
_I32 = np.ctypeslib.ndpointer(dtype=np.int32, flags="C_CONTIGUOUS")


def _load(path: Path) -> ctypes.CDLL:
    lib = ctypes.CDLL(str(path))
    lib.sb_lib_core_size.restype = ctypes.c_ulong
    lib.sb_lib_init.argtypes = [ctypes.c_void_p]
    lib.sb_lib_init.restype = ctypes.c_int
    lib.sb_lib_run.argtypes = [ctypes.c_void_p, ctypes.c_long, _I16, _I16, _U8, _I32, _I16,
                               _U8, _U8, _U8, _U16, _U8, _U8, _U16, _U8, _U8]
    lib.sb_lib_run.restype = None
    lib.sb_lib_start_operation_cycle.argtypes = [ctypes.c_void_p]
    lib.sb_lib_start_operation_cycle.restype = None
    return lib


def check_fresh_default(core: EcuCore, who: str, four_corners: bool) -> None:
    """ValueError (naming `who`) unless `core` is a fresh EcuCore, which the C forms start
    as: not stepped, its event memory as new, the default DTC, plausibility and ride-monitor
    parameters, and (four_corners) every corner fitted."""
    if (not isinstance(core, EcuCore) or core.estimator.ticks != 0
            or (four_corners and not all(core.fitted))):
        raise ValueError(f"{who} needs a fresh EcuCore: not stepped"
                         + (", four fitted corners" if four_corners else "")
                         + ", an event memory as new")
    fresh = EcuCore(core.cal, fitted=core.fitted)
    if core.dtc_snapshot() != fresh.dtc_snapshot():
        raise ValueError(f"{who} needs a fresh EcuCore: an event memory as new")
    if (core.dtc.config != fresh.dtc.config
            or core.plausibility.params != fresh.plausibility.params
            or core.ride_monitor.params != fresh.ride_monitor.params):
        raise ValueError(f"{who}: only the default DTC, plausibility and ride-monitor "
                         "configuration")


class CEcu:
    """A fresh C core (every corner fitted, fresh event memory, default DTC and monitor
    parameters), stepped block by block; `run` continues where the last call stopped."""

    def __init__(self, calibration: Calibration) -> None:
        if not isinstance(calibration, Calibration):
            raise ValueError("CEcu needs an ecu.core.calibration.Calibration")
        self._lib = _load(build_library(calibration))
        self._core = ctypes.create_string_buffer(int(self._lib.sb_lib_core_size()))
        rc = self._lib.sb_lib_init(self._core)
        if rc != 0:
            raise CCoreError(f"the C core refused the calibration (sb_est_init {rc}: -1 a "
                             "low-pass whose coefficients could overflow, -2 a damper "
                             "remainder table beyond int32)")

    @classmethod
    def from_core(cls, core: EcuCore) -> CEcu:
        """A C core in the state of `core`, which must be fresh: not stepped, every corner
        fitted, its event memory as new (`BatchEcu.from_core` also copies a stored one)."""
        check_fresh_default(core, "CEcu.from_core", four_corners=True)
        return cls(core.cal)

    def start_operation_cycle(self) -> None:
        """EcuCore.start_operation_cycle (between `run` blocks)."""
        self._lib.sb_lib_start_operation_cycle(self._core)

    def run(self, body_q4_11: np.ndarray, wheel_q4_11: np.ndarray,
            sample_ok: np.ndarray | None = None, cycle_start_after: tuple[int, ...] = (),
            ride_height_s12: np.ndarray | None = None, ride_fresh: np.ndarray | None = None,
            speed_q9_7: np.ndarray | None = None) -> BatchOutput:
        """Step T ticks, as `BatchEcu.run` (the same arguments, checks and output); `speed_q9_7`
        (T,) the VEHICLE_SPEED raw each tick sees (-1 unknown, the default), which only
        the freeze frames keep."""
        body64, wheel64, ok, ride64, fresh = check_inputs(body_q4_11, wheel_q4_11, sample_ok,
                                                          ride_height_s12, ride_fresh)
        n = body64.shape[0]
        body, wheel, ride = (np.ascontiguousarray(x, dtype=np.int16)
                             for x in (body64, wheel64, ride64))
        speed = (np.full(n, -1, np.int32) if speed_q9_7 is None
                 else np.ascontiguousarray(speed_q9_7, dtype=np.int32))
        if speed.shape != (n,):
            raise ValueError(f"speed_q9_7 must have {n} values, got {speed.shape}")
        cycle = np.zeros(n, np.uint8)
        for t in cycle_start_after:
            if 0 <= int(t) < n:
                cycle[int(t)] = 1
        state = np.zeros((n, 4), np.uint8)
        health = np.zeros((n, 4), np.uint16)
        conf = np.zeros((n, 4), np.uint8)
        sat = np.zeros((n, 4), np.uint8)
        vrel = np.zeros((n, 4), np.uint16)
        dtc = np.zeros((n, N_DTC), np.uint8)
        lamp = np.zeros(n, np.uint8)
        self._lib.sb_lib_run(self._core, n, body, wheel,
                             np.ascontiguousarray(ok, dtype=np.uint8), speed, ride,
                             np.ascontiguousarray(fresh, dtype=np.uint8), cycle, state, health,
                             conf, sat, vrel, dtc, lamp)
        i64 = np.int64
        return BatchOutput(state.astype(i64), health.astype(i64), conf.astype(i64),
                           sat.astype(i64), vrel.astype(i64), dtc.astype(i64),
                           lamp.astype(np.bool_))
