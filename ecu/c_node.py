"""The C node and core (c/shockbench_node.h) behind `ecu.node.EcuNode`'s interface, for replay.

`CNode.from_core(core, send)` compiles the node, the core, the calibration's header and
cantools' generated frame code (`dbc.c_source`) into a shared library (`ecu.c_core`'s
cache) and takes one frame per ctypes call: `on_frame`, `on_idle`, `finish` and `summary`
as EcuNode has them, the frames the C sends passed to `send`. The C steps its core through
a tap (`SB_NODE_CORE_STEP`) that sums the speed each tick was given and notes the corners
with a valid sample, which the replay's distance and per-corner results need (the Python
replay taps EcuCore the same way). tests/test_c_node.py compares the node with EcuNode
frame for frame; tests/test_replay_fast.py the replay through it with the streaming one.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from typing import Any

import can

from ecu.c_core import CCoreError, build_library, check_fresh_default
from ecu.core.pipeline import EcuCore

NODE_LOOP_C = r"""
#include <stddef.h>
#include <stdint.h>
#include "shockbench_calibration.h"
#include "shockbench.h"
#include "shockbench_e2e_ids.h"
#include "shockbench_core.h"

static void sb_lib_tap(sb_core_t *core, const int16_t *body, const int16_t *wheel,
                       const uint8_t *ok, int32_t speed_q9_7, const int16_t *ride,
                       const uint8_t *fresh);
#define SB_NODE_CORE_STEP sb_lib_tap
#include "shockbench_node.h"
#include "shockbench_uds.h"
#include "shockbench.c"

#define SB_LIB_OUT_MAX 12288 /* > 201 ticks x 48 frames, the most one frame can release */

typedef struct {
    sb_core_t core; /* first: the tap finds the struct from the core */
    sb_node_t node;
    int64_t speed_sum_q9_7;
    uint8_t seen[4];
    long n_out;
    long lost_out;
    sb_frame_t out[SB_LIB_OUT_MAX];
    int64_t out_speed_sum_q9_7[SB_LIB_OUT_MAX]; /* the tap's sum when the frame was sent */
    sb_uds_t uds;
    uint8_t version[64];
    uint8_t persist_pending;
    int64_t words[SB_NVM_WORDS]; /* the memory as last persisted */
} sb_lib_node_t;

/* Sums the speed each step is given, notes the corners with a valid sample, steps. */
static void sb_lib_tap(sb_core_t *core, const int16_t *body, const int16_t *wheel,
                       const uint8_t *ok, int32_t speed_q9_7, const int16_t *ride,
                       const uint8_t *fresh) {
    sb_lib_node_t *x = (sb_lib_node_t *)(void *)core;
    int c;
    if (speed_q9_7 > 0) x->speed_sum_q9_7 += speed_q9_7;
    for (c = 0; c < 4; c++) if (ok[c]) x->seen[c] = 1;
    sb_core_step(core, body, wheel, ok, speed_q9_7, ride, fresh);
}

static void sb_lib_send(void *ctx, const sb_frame_t *f) {
    sb_lib_node_t *x = (sb_lib_node_t *)ctx;
    if (x->n_out < SB_LIB_OUT_MAX) {
        x->out_speed_sum_q9_7[x->n_out] = x->speed_sum_q9_7;
        x->out[x->n_out++] = *f;
    } else {
        x->lost_out++;
    }
}

static void sb_lib_persist(void *ctx, const sb_core_t *core) {
    sb_lib_node_t *x = (sb_lib_node_t *)ctx;
    sb_nvm_store_words(&core->dtc, &core->ff, x->words);
    x->persist_pending = 1;
}

unsigned long sb_lib_node_size(void) { return (unsigned long)sizeof(sb_lib_node_t); }
long sb_lib_nvm_words(void) { return SB_NVM_WORDS; }

/* A node on a fresh memory (n_words 0) or on stored words; returns sb_core_init_from_words'
   result (0; > 0 or -1: the words were refused and the memory is fresh; <= -10: the
   calibration). persist 0: no persistence. */
long sb_lib_node_init(sb_lib_node_t *x, const uint8_t *fitted, const int64_t *words,
                      long n_words, int persist, const uint8_t *version, int version_len) {
    long rc;
    int k;
    sb_zero_bytes(x, sizeof *x);
    if (n_words > 0) {
        rc = sb_core_init_from_words(&x->core, &SHOCKBENCH_CALIBRATION, fitted, words, n_words);
    } else {
        rc = sb_core_init(&x->core, &SHOCKBENCH_CALIBRATION, fitted);
        if (rc != 0) rc -= 10;
    }
    sb_node_init(&x->node, &x->core, sb_lib_send, persist ? sb_lib_persist : 0, x);
    if (version_len > 64) version_len = 64;
    for (k = 0; k < version_len; k++) x->version[k] = version[k];
    sb_uds_init(&x->uds, &x->node, x->version, (uint8_t)version_len);
    return rc;
}

/* One UDS request: the response into resp (its length, 0 for none); the frames a clear
   sends are in x->out[0..sb_lib_node_n_out). */
int sb_lib_node_uds(sb_lib_node_t *x, const uint8_t *req, int len, int functional,
                    uint32_t now_ms, uint8_t *resp, int cap) {
    x->n_out = 0;
    return sb_uds_handle(&x->uds, req, len, functional, now_ms, resp, cap);
}

long sb_lib_node_n_out(const sb_lib_node_t *x) { return x->n_out; }
int sb_lib_node_reset_requested(const sb_lib_node_t *x) { return x->uds.reset_requested; }

/* The memory words of the last persist, once (0 when nothing was persisted since). */
const int64_t *sb_lib_node_take_persisted(sb_lib_node_t *x) {
    if (!x->persist_pending) return 0;
    x->persist_pending = 0;
    return x->words;
}

/* Each call starts an empty output list; the frames sent are then in x->out[0..n_out). */
long sb_lib_node_frame(sb_lib_node_t *x, uint32_t id, uint8_t flags, uint8_t len,
                       const uint8_t *data) {
    sb_frame_t f;
    int k;
    x->n_out = 0;
    f.id = id;
    f.flags = flags;
    f.len = len;
    for (k = 0; k < 8; k++) f.data[k] = k < len ? data[k] : 0;
    sb_node_on_frame(&x->node, &f);
    return x->n_out;
}

long sb_lib_node_idle(sb_lib_node_t *x) {
    x->n_out = 0;
    sb_node_on_idle(&x->node);
    return x->n_out;
}

long sb_lib_node_finish(sb_lib_node_t *x) {
    x->n_out = 0;
    sb_node_finish(&x->node);
    return x->n_out;
}

const sb_frame_t *sb_lib_node_out(const sb_lib_node_t *x) { return x->out; }

const int64_t *sb_lib_node_out_speed_sum(const sb_lib_node_t *x) {
    return x->out_speed_sum_q9_7;
}

/* frames_in frames_out ticks late duplicate resyncs, errors[4], operation_cycles,
   seen[4], lost outputs, the speed sum */
void sb_lib_node_counters(const sb_lib_node_t *x, int64_t *v) {
    const sb_node_t *n = &x->node;
    int k;
    v[0] = n->frames_in; v[1] = n->frames_out; v[2] = n->ticks; v[3] = n->late_frames;
    v[4] = n->duplicate_frames; v[5] = n->resyncs;
    for (k = 0; k < SB_NODE_N_ERRORS; k++) v[6 + k] = n->errors[k];
    v[10] = n->operation_cycles;
    for (k = 0; k < 4; k++) v[11 + k] = x->seen[k];
    v[15] = x->lost_out;
    v[16] = x->speed_sum_q9_7;
}
"""

#: EcuNode.summary()'s error kinds, in the order of the C's enum sb_node_error.
ERROR_KINDS = ("UnknownFrameError", "FrameLengthError", "E2ECrcError", "E2ECounterError")
_FLAG_REMOTE, _FLAG_ERROR, _FLAG_EXTENDED = 0x01, 0x02, 0x04


class _Frame(ctypes.Structure):
    _fields_ = [("id", ctypes.c_uint32), ("flags", ctypes.c_uint8), ("len", ctypes.c_uint8),
                ("data", ctypes.c_uint8 * 8)]


def _load(calibration: Any) -> ctypes.CDLL:
    lib = ctypes.CDLL(str(build_library(calibration, node=True)))
    lib.sb_lib_node_size.restype = ctypes.c_ulong
    lib.sb_lib_node_init.argtypes = [ctypes.c_void_p, ctypes.c_char_p,
                                     ctypes.POINTER(ctypes.c_int64), ctypes.c_long,
                                     ctypes.c_int, ctypes.c_char_p, ctypes.c_int]
    lib.sb_lib_node_init.restype = ctypes.c_long
    lib.sb_lib_nvm_words.restype = ctypes.c_long
    lib.sb_lib_node_uds.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int,
                                    ctypes.c_int, ctypes.c_uint32, ctypes.c_char_p,
                                    ctypes.c_int]
    lib.sb_lib_node_uds.restype = ctypes.c_int
    lib.sb_lib_node_n_out.argtypes = [ctypes.c_void_p]
    lib.sb_lib_node_n_out.restype = ctypes.c_long
    lib.sb_lib_node_reset_requested.argtypes = [ctypes.c_void_p]
    lib.sb_lib_node_reset_requested.restype = ctypes.c_int
    lib.sb_lib_node_take_persisted.argtypes = [ctypes.c_void_p]
    lib.sb_lib_node_take_persisted.restype = ctypes.POINTER(ctypes.c_int64)
    lib.sb_lib_node_frame.argtypes = [ctypes.c_void_p, ctypes.c_uint32, ctypes.c_uint8,
                                      ctypes.c_uint8, ctypes.c_char_p]
    for name in ("sb_lib_node_frame", "sb_lib_node_idle", "sb_lib_node_finish"):
        getattr(lib, name).restype = ctypes.c_long
    lib.sb_lib_node_idle.argtypes = [ctypes.c_void_p]
    lib.sb_lib_node_finish.argtypes = [ctypes.c_void_p]
    lib.sb_lib_node_out.argtypes = [ctypes.c_void_p]
    lib.sb_lib_node_out.restype = ctypes.POINTER(_Frame)
    lib.sb_lib_node_out_speed_sum.argtypes = [ctypes.c_void_p]
    lib.sb_lib_node_out_speed_sum.restype = ctypes.POINTER(ctypes.c_int64)
    lib.sb_lib_node_counters.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_int64)]
    lib.sb_lib_node_counters.restype = None
    return lib


class CNode:
    """The C ECU (node, core and UDS server; default DTC and monitor parameters) with
    EcuNode's interface; `send` gets every frame it transmits, `save_snapshot` (if given)
    every changed memory in `EcuCore.dtc_snapshot()`'s words. `snapshot`: start on stored
    words; if the C refuses them, it runs on a fresh memory and `refused_words` holds
    sb_nvm_load_words' result (-1: the length, else the index of the first bad word)."""

    def __init__(self, calibration: Any, send: Callable[[can.Message], None],
                 fitted: tuple[bool, bool, bool, bool] = (True, True, True, True),
                 save_snapshot: Callable[[tuple[int, ...]], None] | None = None,
                 snapshot: tuple[int, ...] | None = None, version: bytes = b"",
                 warn: Callable[[str], None] | None = None) -> None:
        self._lib = _load(calibration)
        self._x = ctypes.create_string_buffer(int(self._lib.sb_lib_node_size()))
        self._n_words = int(self._lib.sb_lib_nvm_words())
        words = (ctypes.c_int64 * max(1, len(snapshot or ())))(*(snapshot or ()))
        rc = self._lib.sb_lib_node_init(self._x, bytes(int(bool(f)) for f in fitted), words,
                                        len(snapshot or ()), int(save_snapshot is not None),
                                        version, len(version))
        if rc <= -10:
            raise CCoreError(f"the C core refused the calibration (sb_est_init {rc + 10})")
        self._out = self._lib.sb_lib_node_out(self._x)
        self._out_speed_sum = self._lib.sb_lib_node_out_speed_sum(self._x)
        self._sending_speed_sum: int | None = None  # while `send` runs: the sum at that frame
        self.send = send
        self.save_snapshot = save_snapshot
        self.last_snapshot: tuple[int, ...] | None = None
        self.fitted = tuple(bool(f) for f in fitted)
        self.warn = warn or (lambda text: None)
        self.refused_words: int | None = int(rc) if rc != 0 else None

    @classmethod
    def from_core(cls, core: EcuCore, send: Callable[[can.Message], None]) -> CNode:
        """The C ECU of `core`'s calibration and variant coding; `core` must be fresh (not
        stepped, its event memory as new) with the default DTC and monitor parameters."""
        check_fresh_default(core, "CNode.from_core", four_corners=False)
        return cls(core.cal, send, core.fitted)

    def _emit(self, n: int) -> None:
        out, sums = self._out, self._out_speed_sum
        try:
            for k in range(n):
                f = out[k]
                self._sending_speed_sum = sums[k]
                self.send(can.Message(arbitration_id=f.id, is_extended_id=False, is_rx=False,
                                      data=bytes(f.data[:f.len])))
        finally:
            self._sending_speed_sum = None

    def _persist(self) -> None:
        if self.save_snapshot is None:
            return
        words = self._lib.sb_lib_node_take_persisted(self._x)
        if words:
            snapshot = tuple(words[:self._n_words])
            if snapshot != self.last_snapshot:  # as EcuNode._persist: a changed memory only
                self.save_snapshot(snapshot)
                self.last_snapshot = snapshot

    def on_frame(self, msg: can.Message) -> None:
        flags = ((_FLAG_REMOTE if msg.is_remote_frame else 0)
                 | (_FLAG_ERROR if msg.is_error_frame else 0)
                 | (_FLAG_EXTENDED if msg.is_extended_id else 0))
        data = b"" if msg.is_remote_frame else bytes(msg.data)
        if len(data) > 8:  # a CAN FD payload: never one of the DBC's lengths
            data = data[:8] + b"\0"  # wrong length either way, counted as such
        self._emit(self._lib.sb_lib_node_frame(self._x, msg.arbitration_id, flags,
                                               min(len(data), 9), data))
        self._persist()

    def on_idle(self) -> None:
        self._emit(self._lib.sb_lib_node_idle(self._x))
        self._persist()

    def finish(self) -> None:
        self._emit(self._lib.sb_lib_node_finish(self._x))
        self._persist()

    def uds(self, request: bytes, functional: bool, now_ms: int) -> bytes | None:
        """The C server's response to one request (None: none); a clear's frames are sent."""
        resp = ctypes.create_string_buffer(4096)
        n = self._lib.sb_lib_node_uds(self._x, request, len(request), int(functional),
                                      now_ms & 0xFFFFFFFF, resp, len(resp))
        self._emit(self._lib.sb_lib_node_n_out(self._x))
        self._persist()
        return resp.raw[:n] if n > 0 else None

    def reset_requested(self) -> int | None:
        r = int(self._lib.sb_lib_node_reset_requested(self._x))
        return None if r < 0 else r

    def _counters(self) -> list[int]:
        v = (ctypes.c_int64 * 17)()
        self._lib.sb_lib_node_counters(self._x, v)
        if v[15]:
            raise CCoreError(f"the C node sent more frames in one call than its buffer holds "
                             f"({v[15]} lost)")
        return list(v)

    @property
    def seen(self) -> list[bool]:
        """Per corner: delivered at least one valid sample (the replay tap's `seen`)."""
        return [bool(x) for x in self._counters()[11:15]]

    def speed_sum_q9_7(self) -> int:
        """Sum over the stepped ticks of the known speed given to the core (inside `send`:
        up to the tick whose step sent the frame)."""
        if self._sending_speed_sum is not None:
            return self._sending_speed_sum
        return self._counters()[16]

    def summary(self) -> dict[str, Any]:
        v = self._counters()
        return {
            "frames_in": v[0], "frames_out": v[1], "ticks": v[2], "late_frames": v[3],
            "duplicate_frames": v[4], "resyncs": v[5],
            "errors": {k: v[6 + i] for i, k in enumerate(ERROR_KINDS) if v[6 + i]},
            "operation_cycles": v[10],
        }


class CUdsServer:
    """`ecu.uds_server.UdsServer`'s interface over the C node's server (for
    `ecu.uds_transport.UdsEndpoint`); `target.reset_requested` as NodeDiagnostics has it."""

    def __init__(self, node: CNode, clock_s: Callable[[], float]) -> None:
        self.node = node
        self.clock_s = clock_s
        self.target = self

    @property
    def reset_requested(self) -> int | None:
        return self.node.reset_requested()

    def handle(self, request: bytes, functional: bool = False) -> bytes | None:
        return self.node.uds(bytes(request), functional, int(self.clock_s() * 1000))
