"""c/shockbench_node.h against ecu/node.py's EcuNode around the Python EcuCore: the same
frames in give the same frames out, byte for byte and in order (DAMPER_STATUS and
DTC_REPORT with their E2E counters and CRCs), the same persisted event memories and the
same counters (frames, ticks, late and duplicate samples, resyncs, refused frames by kind,
operation cycles). The C is built under UBSan with cantools' generated code of `shockbench
dbc --c-source`. The drives: a worn FL damper confirmed, its DTC cleared and all cleared;
ignition off and on; a plant that restarts (SAMPLE_TICK back to 0) and one whose tick jumps
and wraps past 65535; lost, repeated, reordered, CRC-corrupted, truncated, remote and
foreign frames, samples sent twice, receive timeouts, ride heights and the speed missing
for a while; on a car with all four corners and on one without RR."""

from __future__ import annotations

import random
import re
import subprocess
from pathlib import Path

import can
import pytest

from dbc import codec
from dbc.c_source import E2E_HEADER_NAME, HEADER_NAME, SOURCE_NAME
from ecu.calibration_c import calibration_to_c_header
from ecu.calibration_io import load_calibration
from ecu.core.dtc import CDTC, DtcKind, dtc_code, dtc_index
from ecu.core.pipeline import EcuCore
from ecu.diagnostics import NodeDiagnostics
from ecu.node import EcuNode
from ecu.uds_server import UdsServer
from plant.frames import ignition_off_frame, iter_frames
from plant.scenario import Scenario
from plant.sim import run
from tests.c_build import build_driver, needs_cc
from tools.cli import main

pytestmark = needs_cc

CAL = load_calibration()
DTC_REPORT_ID = codec.message("DTC_REPORT").frame_id
ACCEL_IDS = {codec.message(f"ACCEL_{c}").frame_id for c in ("FL", "FR", "RL", "RR")}

DRIVER = r"""
#include <inttypes.h>
#include <stdio.h>
#include <stdint.h>
#include "shockbench_calibration.h"
#include "shockbench.h"
#include "shockbench_e2e_ids.h"
#include "shockbench_node.h"
#include "shockbench_uds.h"
#include "@SOURCE@"

static sb_core_t core;
static sb_node_t node;
static sb_uds_t uds;
static const char version[] = "@VERSION@";
static int64_t words[SB_NVM_WORDS];

static void on_send(void *ctx, const sb_frame_t *f) {
    int k;
    (void)ctx;
    printf("T %lu %u", (unsigned long)f->id, (unsigned)f->len);
    for (k = 0; k < f->len; k++) printf(" %u", (unsigned)f->data[k]);
    printf("\n");
}

static void on_persist(void *ctx, const sb_core_t *k) {
    long i;
    (void)ctx;
    sb_nvm_store_words(&k->dtc, &k->ff, words);
    printf("P");
    for (i = 0; i < SB_NVM_WORDS; i++) printf(" %" PRId64, words[i]);
    printf("\n");
}

int main(void) {
    int f[4], c, k, arg;
    unsigned id, flags, len, v;
    char cmd[2];
    uint8_t fitted[4];
    sb_frame_t frame;
    if (scanf("%d %d %d %d", &f[0], &f[1], &f[2], &f[3]) != 4) return 2;
    for (c = 0; c < 4; c++) fitted[c] = (uint8_t)f[c];
    if (sb_core_init(&core, &SHOCKBENCH_CALIBRATION, fitted) != 0) return 3;
    sb_node_init(&node, &core, on_send, on_persist, 0);
    sb_uds_init(&uds, &node, (const uint8_t *)version, (uint8_t)(sizeof version - 1));
    while (scanf("%1s", cmd) == 1) {
        if (cmd[0] == 'F') {
            if (scanf("%u %u %u", &id, &flags, &len) != 3 || len > 8) return 2;
            frame.id = id;
            frame.flags = (uint8_t)flags;
            frame.len = (uint8_t)len;
            for (k = 0; k < (int)len; k++) {
                if (scanf("%u", &v) != 1) return 2;
                frame.data[k] = (uint8_t)v;
            }
            sb_node_on_frame(&node, &frame);
        } else if (cmd[0] == 'I') {
            sb_node_on_idle(&node);
        } else if (cmd[0] == 'C') {
            if (scanf("%d", &arg) != 1) return 2;
            sb_node_clear_dtcs(&node, arg);
        } else if (cmd[0] == 'U') {
            static uint8_t req[64], resp[4096];
            unsigned functional, now_ms;
            int n, r;
            if (scanf("%u %u %u", &functional, &now_ms, &len) != 3 || len > 64) return 2;
            for (k = 0; k < (int)len; k++) {
                if (scanf("%u", &v) != 1) return 2;
                req[k] = (uint8_t)v;
            }
            n = sb_uds_handle(&uds, req, (int)len, (int)functional, now_ms, resp,
                              (int)sizeof resp);
            printf("R %d", (int)uds.reset_requested);
            for (r = 0; r < n; r++) printf(" %u", (unsigned)resp[r]);
            printf("\n");
        } else if (cmd[0] == 'E') {
            sb_node_finish(&node);
            printf("S %u %u %u %u %u %u %u %u %u %u %u\n", (unsigned)node.frames_in,
                   (unsigned)node.frames_out, (unsigned)node.ticks,
                   (unsigned)node.late_frames, (unsigned)node.duplicate_frames,
                   (unsigned)node.resyncs, (unsigned)node.errors[SB_NODE_ERR_NOT_DATA],
                   (unsigned)node.errors[SB_NODE_ERR_LENGTH],
                   (unsigned)node.errors[SB_NODE_ERR_CRC],
                   (unsigned)node.errors[SB_NODE_ERR_COUNTER], (unsigned)node.operation_cycles);
        } else {
            return 2;
        }
    }
    return 0;
}
"""

ERROR_KINDS = ("UnknownFrameError", "FrameLengthError", "E2ECrcError", "E2ECounterError")


@pytest.fixture(scope="module")
def driver(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("c_node")
    assert main(["dbc", "--c-source", str(tmp)]) == 0  # write_c_sources
    assert {p.name for p in tmp.iterdir()} == {HEADER_NAME, SOURCE_NAME, E2E_HEADER_NAME}
    for name in (HEADER_NAME, SOURCE_NAME):  # reproducible: no time of generation stamped
        assert not re.search(r"\d\d:\d\d:\d\d", (tmp / name).read_text()), name
    (tmp / "shockbench_calibration.h").write_text(calibration_to_c_header(CAL))
    version = NodeDiagnostics(EcuNode(EcuCore(CAL), lambda m: None), EcuCore(CAL)) \
        .software_version().decode("ascii")
    source = DRIVER.replace("@SOURCE@", str(tmp / SOURCE_NAME)).replace("@VERSION@", version)
    return build_driver(source, tmp, "node", include=tmp)


# ---- scripts: ("F", can.Message) | ("I",) | ("C", index or -1) ---------------------------

def _drive(sc: Scenario, start_tick: int, cycle_number: int) -> list[can.Message]:
    r = run(sc)
    frames = list(iter_frames(r, start_tick=start_tick, cycle_number=cycle_number))
    return frames + [ignition_off_frame(start_tick + len(r.time_s), cycle_number)]


def _faulty(frames: list[can.Message], rng: random.Random) -> list[tuple]:
    """The frames with faults: lost, repeated, swapped with the next, CRC-corrupted, short,
    as remote frames, foreign ids, receive timeouts, ACCEL samples sent twice."""
    script: list[tuple] = []
    held: can.Message | None = None
    for m in frames:
        u = rng.random()
        if u < 0.01:
            continue  # lost
        if u < 0.015:
            script.append(("F", m))  # repeated
        elif u < 0.02:
            m = can.Message(arbitration_id=m.arbitration_id, is_extended_id=False,
                            data=bytes([m.data[0] ^ 0x20]) + bytes(m.data[1:]))
        elif u < 0.022:
            m = can.Message(arbitration_id=m.arbitration_id, is_extended_id=False,
                            data=bytes(m.data[:-1]))
        elif u < 0.024:
            script.append(("F", can.Message(arbitration_id=m.arbitration_id,
                                            is_extended_id=False, is_remote_frame=True,
                                            dlc=len(m.data))))
        elif u < 0.026:
            script.append(("F", can.Message(arbitration_id=0x7A0, is_extended_id=False,
                                            data=bytes(8))))
        elif u < 0.027:
            script.append(("I",))
        elif u < 0.03 and held is None:
            held = m  # goes after the next frame
            continue
        elif u < 0.033 and m.arbitration_id in ACCEL_IDS:
            # the same sample sent twice, the second with the next counter (a valid frame)
            script.append(("F", m))
            sig = codec.message_by_id(m.arbitration_id).decode(
                bytes(m.data), decode_choices=False, scaling=False)
            name = codec.message_by_id(m.arbitration_id).name
            counter = (int(sig["COUNTER"]) + 1) % 16
            m = codec.encode(name, {k: int(v) for k, v in sig.items()
                                    if k not in ("CRC", "COUNTER")}, counter)
        script.append(("F", m))
        if held is not None:
            script.append(("F", held))
            held = None
    return script


def _lines(fitted: tuple[bool, ...], script: list[tuple]) -> str:
    out = [" ".join(str(int(f)) for f in fitted)]
    for item in script:
        if item[0] == "F":
            m = item[1]
            data = b"" if m.is_remote_frame else bytes(m.data)
            out.append(f"F {m.arbitration_id} {1 if m.is_remote_frame else 0} {len(data)} "
                       + " ".join(str(b) for b in data))
        elif item[0] == "I":
            out.append("I")
        elif item[0] == "U":
            _, functional, now_ms, req = item
            out.append(f"U {int(functional)} {now_ms} {len(req)} "
                       + " ".join(str(b) for b in req))
        else:
            out.append(f"C {item[1]}")
    out.append("E")
    return "\n".join(out) + "\n"


def _python(fitted: tuple[bool, bool, bool, bool], script: list[tuple]):
    """What EcuNode around EcuCore sends and persists for `script`, and its counters."""
    core = EcuCore(CAL, fitted=fitted)
    sent: list[tuple[int, bytes]] = []
    saved: list[tuple[int, ...]] = []
    responses: list[tuple[int, bytes]] = []
    node = EcuNode(core, lambda m: sent.append((m.arbitration_id, bytes(m.data))),
                   save_snapshot=saved.append, warn=lambda text: None)
    diag = NodeDiagnostics(node, core)
    clock = [0.0]
    server = UdsServer(diag, clock_s=lambda: clock[0])
    for item in script:
        if item[0] == "F":
            node.on_frame(item[1])
        elif item[0] == "I":
            node.on_idle()
        elif item[0] == "U":
            _, functional, now_ms, req = item
            clock[0] = now_ms / 1000.0
            resp = server.handle(bytes(req), functional=functional) or b""
            reset = -1 if diag.reset_requested is None else diag.reset_requested
            responses.append((reset, resp))
        else:
            core.clear_dtcs(None if item[1] < 0 else item[1])
            node.dtcs_changed(core.dtc.status_bytes(), core.dtc.amber_lamp())
    node.finish()
    s = node.summary()
    counters = [s["frames_in"], s["frames_out"], s["ticks"], s["late_frames"],
                s["duplicate_frames"], s["resyncs"], *(s["errors"].get(k, 0) for k in ERROR_KINDS),
                s["operation_cycles"]]
    assert set(s["errors"]) <= set(ERROR_KINDS), s["errors"]
    return sent, saved, counters, responses


def _c(driver: Path, fitted: tuple[bool, ...], script: list[tuple]):
    proc = subprocess.run([str(driver)], input=_lines(fitted, script), capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0 and not proc.stderr, proc.stderr[:2000]
    sent, saved, counters, responses = [], [], None, []
    for line in proc.stdout.splitlines():
        kind, *v = line.split()
        if kind == "R":
            responses.append((int(v[0]), bytes(int(b) for b in v[1:])))
        elif kind == "T":
            sent.append((int(v[0]), bytes(int(b) for b in v[2:])))
        elif kind == "P":
            words = tuple(int(w) for w in v)
            if not saved or saved[-1] != words:  # the caller writes a changed memory only
                saved.append(words)
        else:
            counters = [int(x) for x in v]
    return sent, saved, counters, responses


def compare(driver: Path, fitted: tuple[bool, bool, bool, bool], script: list[tuple]):
    """C against Python on `script`; returns the Python's frames sent, counters and UDS
    (reset request, response) pairs, which the C's equal."""
    want_sent, want_saved, want_counters, want_responses = _python(fitted, script)
    have_sent, have_saved, have_counters, have_responses = _c(driver, fitted, script)
    requests = [item[3] for item in script if item[0] == "U"]
    for req, a, b in zip(requests, have_responses, want_responses, strict=True):
        assert a == b, f"request {bytes(req).hex()}: C {a}, Python {b}"
    assert have_counters == want_counters
    assert len(have_sent) == len(want_sent)
    for k, (a, b) in enumerate(zip(have_sent, want_sent, strict=True)):
        assert a == b, f"frame {k} of {len(want_sent)}: C {a}, Python {b}"
    assert have_saved == want_saved
    return want_sent, want_counters, want_responses


def _confirmed_damper(sent: list[tuple[int, bytes]], corner: int) -> bool:
    """A DTC_REPORT of the corner's damper DTC with confirmedDTC set."""
    code = dtc_code(DtcKind.DAMPER, corner)
    db = codec.message("DTC_REPORT")
    for fid, data in sent:
        if fid == DTC_REPORT_ID:
            s = db.decode(data, decode_choices=False, scaling=False)
            if s["DTC_CODE"] == code and s["DTC_STATUS"] & CDTC:
                return True
    return False


def test_a_worn_damper_confirmed_cleared_and_a_new_cycle(driver) -> None:
    worn = Scenario(road_class="C", speed_kph=80.0, duration_s=100.0, seed=5, model="full",
                    sensor="mems", health=(0.5, 1.0, 1.0, 1.0))
    script: list[tuple] = [("F", m) for m in _drive(worn, 0, 1)]
    script += [("C", dtc_index(DtcKind.DAMPER, 0)), ("C", -1)]
    again = Scenario(road_class="B", speed_kph=60.0, duration_s=15.0, seed=6, model="full",
                     sensor="mems")
    script += [("F", m) for m in _drive(again, 20_100, 2)]  # 100 ticks after the first
    sent, counters, _ = compare(driver, (True, True, True, True), script)
    assert _confirmed_damper(sent, 0) and not _confirmed_damper(sent, 1)
    assert counters[-1] == 2  # two operation cycles
    assert counters[5] == 0  # the second drive's tick is ahead by less than a gap


def test_faulty_frames_restarts_and_a_wrapping_tick_without_rr(driver) -> None:
    rng = random.Random(11)
    a = Scenario(road_class="D", speed_kph=50.0, duration_s=20.0, seed=7, model="full",
                 sensor="mems", health=(1.0, 0.6, 1.0, 1.0))
    b = Scenario(road_class="C", speed_kph=90.0, duration_s=15.0, seed=8, model="full",
                 sensor="mems")
    ride_id, speed_id = (codec.message(n).frame_id for n in ("RIDE_HEIGHT", "VEHICLE_SPEED"))
    first = [m for m in _drive(a, 0, 1)  # ticks 0 .. 3999; no ride heights 8-10 s, no speed
             if not (m.arbitration_id == ride_id and 8.0 <= m.timestamp < 10.0)  # 12-13 s
             and not (m.arbitration_id == speed_id and 12.0 <= m.timestamp < 13.0)]
    script = _faulty(first, rng)
    # SAMPLE_TICK 63536: nearer below 0 than above 3999, so unwrapped to -2000, far in the
    # past (a resync); it wraps past 65535 to 1000
    script += _faulty(_drive(b, 64_536 - 1000, 2), rng)
    script += _faulty(_drive(a, 0, 3), rng)  # the plant restarted
    fitted = (True, True, True, False)
    sent, counters, _ = compare(driver, fitted, script)
    frames_in, _, ticks, late, duplicate, resyncs, not_data, length, crc, counter, cycles = \
        counters
    assert resyncs == 2 and cycles == 3
    assert late > 0 and duplicate > 0 and min(not_data, length, crc, counter) > 0
    assert ticks > 0.99 * (4000 + 3000 + 4000)  # the three drives, gaps filled
    rr_status = codec.message("DAMPER_STATUS_RR").frame_id
    assert rr_status not in {fid for fid, _ in sent}


def _battery(fl_damper: str, fl_e2e: str) -> list[tuple[bool, str]]:
    """(functional, request hex): every service and sub-function, records present and not,
    wrong lengths, unknown codes and DIDs, suppressed responses."""
    physical = [
        "1901FF", "190209", "1902FF", "190A", "1903", "1914", "1907", "19", "190A00",
        f"1904{fl_damper}FF", f"1904{fl_damper}01", f"1904{fl_damper}02", f"1904{fl_e2e}FF",
        f"1904{fl_damper}03", "1904123456FF", f"1906{fl_damper}FF", f"1906{fl_damper}04",
        f"1906{fl_damper}05", f"1906{fl_damper}",
        "22FD00", "22FD00FD01FD02FD03", "22FD10FD11FD12FD13FD20", "22FD30FD31FD32FD33",
        "22F195", "22FE00", "22FD", "22FD00FD", "22FD14",
        "3E00", "3E80", "3E01", "1002", "10", "1101", "1183", "1105", "AA", "8501",
        "14123456", "14FFFF",
    ]
    extended = ["1003", "8502", "8501FFFFFF", "8502123456", "850201", "8503", "1083",
                "8502", "1001"]  # back to the default session: the DTC setting on again
    functional = ["AA", "1105", "1904123456FF", "8502", "3E80", "1901FF"]
    return ([(False, r) for r in physical] + [(False, r) for r in extended]
            + [(True, r) for r in functional])


def test_uds_requests_answered_as_the_python_server(driver) -> None:
    """c/shockbench_uds.h against ecu/uds_server.py over ecu/diagnostics.py, on the same
    node state: the worn drive with the battery of requests before its first tick, while
    the FL damper debounces, after its confirmation (freeze frames stored), with the DTC
    setting off for 20 s (extended session), after an S3 timeout, a clear of one DTC by
    UDS and of all, and in the next operation cycle."""
    fl_damper = f"{dtc_code(DtcKind.DAMPER, 0):06X}"
    fl_e2e = f"{dtc_code(DtcKind.FRAME_E2E, 0):06X}"
    battery = _battery(fl_damper, fl_e2e)
    worn = Scenario(road_class="C", speed_kph=80.0, duration_s=100.0, seed=5, model="full",
                    sensor="mems", health=(0.5, 1.0, 1.0, 1.0))
    frames = _drive(worn, 0, 1)
    script: list[tuple] = []

    def at(t_ms: int, requests: list[tuple[bool, str]]) -> None:
        script.extend(("U", functional, t_ms, bytes.fromhex(r)) for functional, r in requests)

    at(0, battery)  # before any frame
    marks = {int(len(frames) * f): f for f in (0.2, 0.3, 0.5, 0.9)}
    for k, m in enumerate(frames):
        script.append(("F", m))
        if k in marks:
            t_ms = int(m.timestamp * 1000)
            at(t_ms, battery)
            if marks[k] == 0.3:  # DTC setting off until the S3 timeout 5 s after 0.5's
                at(t_ms, [(False, "1003"), (False, "8502")])
                for s in range(1, 5):
                    at(t_ms + 4000 * s, [(False, "3E00")])  # keeps the session
    t_end = int(frames[-1].timestamp * 1000)
    at(t_end, battery)
    at(t_end + 10_000, [(False, "8502"), (False, f"14{fl_damper}")] + battery)
    at(t_end + 10_500, [(False, "14FFFFFF")] + battery)
    # S3: a non-default session holds 4.9 s without a request, not 5.1 s
    at(t_end + 20_000, [(False, "1003")])
    at(t_end + 24_900, [(False, "8501")])  # still extended: positive
    at(t_end + 30_000, [(False, "8501")])  # ended: 0x7F
    again = Scenario(road_class="B", speed_kph=60.0, duration_s=15.0, seed=6, model="full",
                     sensor="mems")
    script += [("F", m) for m in _drive(again, 20_100, 2)]
    at(t_end + 40_000, battery)
    sent, _, answered = compare(driver, (True, True, True, True), script)
    assert _confirmed_damper(sent, 0)
    responses = dict(zip((k for k, item in enumerate(script) if item[0] == "U"),
                         answered, strict=True))
    s3 = [responses[k][1] for k, item in enumerate(script)
          if item[0] == "U" and item[2] in (t_end + 24_900, t_end + 30_000)]
    assert s3 == [bytes.fromhex("C501"), bytes.fromhex("7F857F")]
    first = [responses[k][1] for k, item in enumerate(script) if item[0] == "U"][:2]
    # before the first tick every one of the 44 DTCs is testNotCompleted (a status bit set)
    assert first[0] == bytes.fromhex("5901FF01002C")
