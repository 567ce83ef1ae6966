"""c/shockbench_core.h against ecu/core/pipeline.EcuCore: the outputs of every tick (each
corner's state, health, confidence, saturation count and VREL_RMS, the 44 DTC status
bytes, the amber lamp) and, every 200 ticks and after every command, the whole state
(estimator, accelerometer and ride-height plausibility monitors, event memory, freeze
frames, held samples), compiled with -fsanitize=undefined. The drives confirm a worn
damper, fail sensors (stuck body accelerometer, lost frames, a stuck ride-height sensor),
start operation cycles, clear one DTC and all, and restart the core from its stored event
memory and freeze frames."""

from __future__ import annotations

import random

import numpy as np
import pytest

from ecu.calibration_c import calibration_to_c_header
from ecu.calibration_io import load_calibration
from ecu.core.dtc import CDTC, TF, TFSLC, DtcKind, dtc_index
from ecu.core.estimator import SENSOR_FAULT, WORN
from ecu.core.pipeline import CoreInput, EcuCore
from plant.scenario import Scenario
from tests.c_build import build_driver, needs_cc, run_driver
from tests.c_estimator_dump import C_DUMP, python_dump
from tests.estimator_drive import campaign_inputs
from tests.test_c_estimator import plant_inputs

pytestmark = needs_cc

CAL = load_calibration()
DUMP_TICKS = 200

DRIVER = r"""
#include <inttypes.h>
#include <stdio.h>
#include <stdint.h>
#include "shockbench_calibration.h"
#include "shockbench_core.h"

@C_DUMP@

static sb_core_t core;

static void dump_channel(const sb_channel_mon_t *ch) {
    put(ch->last_raw_s16); put(ch->run_u16); put(ch->level_sum_s32);
    put(ch->level_count_u32); put(ch->level_clipped_u16);
}

static void dump_record(const sb_ff_record_t *r) {
    put(r->present);
    if (!r->present) { int i; for (i = 0; i < 14; i++) put(0); return; }
    put(r->cycle_u16); put(r->tick_u32); put(r->speed_q9_7); put(r->state_u8);
    put(r->health_u16); put(r->confidence_u8); put(r->vrel_rms_u16); put(r->load_kg_u16);
    put(r->ride_load_kg_u16); put(r->near_stop_u16); put(r->ride_trusted_u8);
    put(r->body_q4_11); put(r->wheel_q4_11); put(r->ride_s12);
}

static void dump_core(const sb_core_t *k) {
    int c, i;
    dump_est(&k->est, k->cal);
    for (c = 0; c < 4; c++) {
        put(k->plaus[c].missing_u16); put(k->plaus[c].e2e_ticks_u16);
        put(k->plaus[c].e2e_invalid_u16);
        dump_channel(&k->plaus[c].body);
        dump_channel(&k->plaus[c].wheel);
    }
    put(k->ride.sat);
    for (c = 0; c < 4; c++) for (i = 0; i < 7; i++) put(k->ride.x_s32[c][i]);
    for (c = 0; c < 4; c++) for (i = 0; i < 7; i++) put(k->ride.r_s32[c][i]);
    for (c = 0; c < 4; c++) put(k->ride.held_s16[c]);
    for (c = 0; c < 4; c++) put(k->ride.age_u8[c]);
    put(k->ride.ticks_u16);
    for (c = 0; c < 4; c++) put(k->ride.n_u16[c]);
    for (c = 0; c < 4; c++) put(k->ride.sxx_s64[c]);
    for (c = 0; c < 4; c++) put(k->ride.srr_s64[c]);
    for (c = 0; c < 4; c++) put(k->ride.sxr_s64[c]);
    for (c = 0; c < 4; c++) put(k->ride.verdict_u8[c]);
    for (i = 0; i < SB_N_DTC; i++) {
        put(k->dtc.status_u8[i]); put(k->dtc.debounce_s16[i]); put(k->dtc.failed_cycles_u8[i]);
        put(k->dtc.healing_cycles_u8[i]); put(k->dtc.aging_cycles_u8[i]); put(k->dtc.tf_rose[i]);
    }
    put(k->dtc.n_tf_rose_u8); put(k->dtc.ignition_on); put(k->dtc.dtc_setting_on);
    put(k->ff.cycle_u16); put(k->ff.tick_u32);
    for (i = 0; i < SB_N_DTC; i++) {
        put(k->ff.occurrences_u8[i]);
        dump_record(&k->ff.first[i]);
        dump_record(&k->ff.latest[i]);
    }
    for (c = 0; c < 4; c++) put(k->last_body[c]);
    for (c = 0; c < 4; c++) put(k->last_wheel[c]);
    printf("\n");
}

int main(void) {
    const shockbench_calibration_t *cal = &SHOCKBENCH_CALIBRATION;
    int f[4], v[21], c, i, arg;
    char cmd[2];
    int16_t body[4], wheel[4], ride[4];
    uint8_t ok[4], fresh[4], fitted[4];
    if (scanf("%d %d %d %d", &f[0], &f[1], &f[2], &f[3]) != 4) return 2;
    for (c = 0; c < 4; c++) fitted[c] = (uint8_t)f[c];
    if (sb_core_init(&core, cal, fitted) != 0) return 3;
    while (scanf("%1s", cmd) == 1) {
        if (cmd[0] == 'T' || cmd[0] == 'D') {
            for (i = 0; i < 21; i++) if (scanf("%d", &v[i]) != 1) return 2;
            for (c = 0; c < 4; c++) {
                body[c] = (int16_t)v[c];
                wheel[c] = (int16_t)v[4 + c];
                ok[c] = (uint8_t)v[8 + c];
                ride[c] = (int16_t)v[13 + c];
                fresh[c] = (uint8_t)v[17 + c];
            }
            sb_core_step(&core, body, wheel, ok, v[12], ride, fresh);
            for (c = 0; c < 4; c++) {
                const sb_corner_status_t *s = &core.corners[c];
                put(s->state); put(s->health_q15); put(s->confidence_halfpct);
                put(s->saturation_count); put(s->vrel_rms_q6_mmps);
            }
            for (i = 0; i < SB_N_DTC; i++) put(core.dtc.status_u8[i]);
            put(core.amber_lamp);
            printf("\n");
            if (cmd[0] == 'D') dump_core(&core);
        } else if (cmd[0] == 'C') {
            sb_core_start_operation_cycle(&core);
            dump_core(&core);
        } else if (cmd[0] == 'X') {
            if (scanf("%d", &arg) != 1) return 2;
            sb_core_clear_dtcs(&core, arg);
            dump_core(&core);
        } else if (cmd[0] == 'W') {
            static int64_t words[SB_NVM_WORDS + 8];
            long n, rc;
            if (scanf("%ld", &n) != 1 || n < 0 || n > SB_NVM_WORDS + 8) return 2;
            for (i = 0; i < n; i++) if (scanf("%" SCNd64, &words[i]) != 1) return 2;
            rc = sb_core_init_from_words(&core, cal, fitted, words, n);
            if (rc <= -10) return 3;
            printf("load %s\n", rc == 0 ? "accepted" : "refused");
            dump_core(&core);
        } else if (cmd[0] == 'S') {
            static int64_t words[SB_NVM_WORDS];
            sb_nvm_store_words(&core.dtc, &core.ff, words);
            for (i = 0; i < SB_NVM_WORDS; i++) put(words[i]);
            printf("\n");
        } else if (cmd[0] == 'R') {
            sb_dtc_t memory = core.dtc;
            sb_ff_t frames = core.ff;
            if (sb_core_init_restored(&core, cal, fitted, &memory, &frames) != 0) return 3;
            dump_core(&core);
        } else {
            return 2;
        }
    }
    return 0;
}
"""


def _record_words(rec) -> list[int]:
    return [0] * 15 if rec is None else [1, *rec.words()]


def python_core_dump(core: EcuCore) -> list[int]:
    """The driver's dump_core, field for field, from the Python core."""
    out = python_dump(core.estimator)
    for cm in core.plausibility.corners:
        out += [cm.missing_u16, cm.e2e_ticks_u16, cm.e2e_invalid_u16]
        for ch in (cm.body, cm.wheel):
            out += [ch.last_raw_s16, ch.run_u16, ch.level_sum_s32, ch.level_count_u32,
                    ch.level_clipped_u16]
    rm = core.ride_monitor
    out.append(rm.sat.count_u16)
    out += [x for row in rm.x_s32 for x in row] + [x for row in rm.r_s32 for x in row]
    out += rm.held_s16 + rm.age_u8 + [rm.ticks_u16] + rm.n_u16 + rm.sxx_s64 + rm.srr_s64
    out += rm.sxr_s64 + rm.verdict_u8
    d = core.dtc
    for i in range(len(d.status_u8)):
        out += [d.status_u8[i], d.debounce_s16[i], d.failed_cycles_u8[i],
                d.healing_cycles_u8[i], d.aging_cycles_u8[i], int(d.tf_rose[i])]
    out += [d.n_tf_rose_u8, int(d.ignition_on), int(d.dtc_setting_on)]
    ff = core.freeze
    out += [ff.cycle_u16, ff.tick_u32]
    for i in range(ff.n_dtc):
        out.append(ff.occurrences_u8[i])
        out += _record_words(ff.first[i]) + _record_words(ff.latest[i])
    out += core._last_body + core._last_wheel
    return out


def _outputs(o) -> list[int]:
    out: list[int] = []
    for s in o.corners:
        out += [s.state, s.health_q15, s.confidence_halfpct, s.saturation_count,
                s.vrel_rms_q6_mmps]
    return out + list(o.dtc_status) + [int(o.amber_lamp)]


@pytest.fixture(scope="module")
def driver(tmp_path_factory: pytest.TempPathFactory):
    tmp = tmp_path_factory.mktemp("c_core")
    (tmp / "shockbench_calibration.h").write_text(calibration_to_c_header(CAL))
    return build_driver(DRIVER.replace("@C_DUMP@", C_DUMP), tmp, "core_driver", include=tmp)


def core_input(tick: int, r: list[int]) -> CoreInput:
    """A script row (body, wheel, ok, speed, ride, fresh: 21 ints) as EcuCore's input."""
    return CoreInput(tick, tuple(r[0:4]), tuple(r[4:8]),  # type: ignore[arg-type]
                     tuple(bool(x) for x in r[8:12]), r[12],  # type: ignore[arg-type]
                     tuple(r[13:17]), tuple(bool(x) for x in r[17:21]))  # type: ignore[arg-type]


def python_core(rows: list[list[int]]) -> EcuCore:
    """A fresh Python core after the script rows `rows` (no commands)."""
    core = EcuCore(CAL)
    for k, r in enumerate(rows):
        core.step(core_input(k + 1, r))
    return core


def compare(driver, script: list, fitted: tuple[bool, ...] = (True,) * 4) -> EcuCore:
    """Run a script on both: rows of 21 ints (body, wheel, ok, speed, ride, fresh: one
    tick), or the commands "C" (start an operation cycle), ("X", index) (clear one DTC,
    -1 all), "R" (restart from the stored memory), "S" (the memory's words, as
    `EcuCore.dtc_snapshot`) and ("W", words) (restart from those words, or fresh where
    they are refused). Returns the final Python core."""
    core = EcuCore(CAL, fitted=fitted)  # type: ignore[arg-type]
    lines = [" ".join(str(int(f)) for f in fitted)]
    expected: list[tuple[str, list[int]]] = []
    tick = 0
    for item in script:
        if isinstance(item, str) and item == "C":
            core.start_operation_cycle()
            lines.append("C")
            expected.append(("cycle", python_core_dump(core)))
        elif isinstance(item, str) and item == "S":
            lines.append("S")
            expected.append(("stored words", list(core.dtc_snapshot())))
        elif isinstance(item, tuple) and item[0] == "W":
            words = list(item[1])
            lines.append(f"W {len(words)} " + " ".join(map(str, words)))
            try:
                core = EcuCore(CAL, dtc_snapshot=tuple(words), fitted=fitted)  # type: ignore[arg-type]
                verdict = "accepted"
            except ValueError:
                core = EcuCore(CAL, fitted=fitted)  # type: ignore[arg-type]
                verdict = "refused"
            expected.append(("load", ["load", verdict]))
            expected.append(("load state", python_core_dump(core)))
        elif isinstance(item, str) and item == "R":
            core = EcuCore(CAL, dtc_snapshot=core.dtc_snapshot(), fitted=fitted)  # type: ignore[arg-type]
            lines.append("R")
            expected.append(("restart", python_core_dump(core)))
        elif isinstance(item, tuple) and item[0] == "X":
            core.clear_dtcs(None if item[1] < 0 else item[1])
            lines.append(f"X {item[1]}")
            expected.append((f"clear {item[1]}", python_core_dump(core)))
        else:
            r = [int(x) for x in item]
            tick += 1
            out = core.step(core_input(tick, r))
            dump = tick % DUMP_TICKS == 0
            lines.append(("D " if dump else "T ") + " ".join(map(str, r)))
            expected.append((f"tick {tick} outputs", _outputs(out)))
            if dump:
                expected.append((f"tick {tick} state", python_core_dump(core)))
    got = run_driver(driver, "\n".join(lines) + "\n")
    assert len(got) == len(expected)
    for (what, want), line in zip(expected, got, strict=True):
        if what == "load":
            assert line.split() == want, f"{what}: C {line!r}, Python {want}"
            continue
        have = [int(x) for x in line.split()]
        if have != want:
            i = next((j for j, (a, b) in enumerate(zip(have, want, strict=False)) if a != b),
                     min(len(have), len(want)))
            pytest.fail(f"{what}: word {i} is {have[i] if i < len(have) else None} in C, "
                        f"{want[i] if i < len(want) else None} in Python")
    return core


def _rows(x: np.ndarray, speed_q9_7: int) -> list[list[int]]:
    """Plant inputs (n, 20) as script rows with a speed."""
    n = x.shape[0]
    return np.hstack([x[:, :12], np.full((n, 1), speed_q9_7, np.int64), x[:, 12:]]).tolist()


def test_a_worn_damper_is_confirmed_frozen_cleared_and_survives_a_restart(driver) -> None:
    sc = Scenario(road_class="C", speed_kph=80.0, duration_s=130.0, seed=4, model="full",
                  sensor="mems", health=(0.6, 1.0, 0.9, 1.0), friction_n=40.0)
    rows = _rows(plant_inputs(sc), 80 * 128)
    fl = dtc_index(DtcKind.DAMPER, 0)
    script: list = [*rows[:20000], "C", *rows[20000:22000], "R", *rows[22000:24000],
                    ("X", fl), *rows[24000:25000], ("X", -1), *rows[25000:]]
    core = compare(driver, script)
    assert core.freeze.cycle_u16 == 0  # the clear of every DTC restarted the count
    # before the clears the FL damper was confirmed with a freeze frame: run that part alone
    part = python_core(rows[:20000])
    assert part.dtc.status_u8[fl] & CDTC and part.freeze.first[fl] is not None
    assert part.freeze.first[fl].state_u8 == WORN


def test_failing_sensors_and_a_stuck_ride_height_sensor(driver) -> None:
    sc = Scenario(road_class="B", speed_kph=60.0, duration_s=60.0, seed=8, model="full",
                  sensor="mems", health=(0.9, 0.7, 1.0, 1.0))
    rows = _rows(plant_inputs(sc), 60 * 128)
    bad = (19, 20, 21, 22, 21, 21, 22, 21, 22, 20)
    for k, r in enumerate(rows):
        if k >= 3000:
            r[0] = 2051  # FL body accelerometer stuck
        if 6000 <= k < 6600:
            r[11] = 0  # RR frames lost for 3 s
        if k >= 4000:
            r[14] = 300  # FR ride height stuck
        if 9000 <= k < 9200:
            r[12] = -1  # speed unknown
        if 1000 <= k < 3000 and (k % 200) % 9 == 0 and (k % 200) // 9 < bad[k // 200 - 5]:
            r[10] = 0  # RL: 19-22 invalid samples per E2E window (limit 20)
    core = compare(driver, rows)
    assert core.dtc.status_u8[dtc_index(DtcKind.BODY_STUCK, 0)] & TF
    assert core.dtc.status_u8[dtc_index(DtcKind.FRAME_LOST, 3)] & CDTC
    assert core.ride_monitor.verdict_u8[1] == 2  # FAILED
    assert core.dtc.status_u8[dtc_index(DtcKind.FRAME_E2E, 2)] & TFSLC
    assert core.step(CoreInput(len(rows) + 1, tuple(rows[-1][0:4]), tuple(rows[-1][4:8]),
                               (True,) * 4, 0)).corners[0].state == SENSOR_FAULT


def test_random_inputs_on_a_car_without_its_rr_corner(driver) -> None:
    rng = random.Random(5)
    script: list = []
    level = [2048] * 8
    for k in range(8000):
        if k % 400 == 0:
            mode = rng.choice(("noise", "full", "flat", "walk"))
        row = []
        for s in range(8):
            if mode == "full":
                v = rng.choice((32767, -32768, rng.randint(-32768, 32767)))
            elif mode == "flat":
                v = level[s] if rng.random() < 0.95 else rng.randint(-32768, 32767)
            elif mode == "walk":
                level[s] = max(-32768, min(32767, level[s] + rng.randint(-200, 200)))
                v = level[s]
            else:
                v = rng.randint(-2500, 2500) + 2048
            row.append(v)
        ok = [int(rng.random() > 0.03) for _ in range(4)]
        speed = rng.choice((-1, rng.randint(0, 0xFFFF), 70000))
        ride = [rng.randint(-2048, 2047) for _ in range(4)]
        fresh = [int(rng.random() < 0.3) for _ in range(4)]
        script.append(row + ok + [speed] + ride + fresh)
        if k in (2500, 6100):
            script.append("C")
        if k == 4000:
            script.append("R")
    compare(driver, script, fitted=(True, True, True, False))


def test_a_campaign_drive_whose_first_estimates_read_above_one(driver) -> None:
    """The first 30 s of campaign run full-099: its first healths read 1.7-1.8, so the
    spread of the estimates exceeds 32767 (an unsigned word). The C core once held it in an
    int16 and differed here from the Python, found by `shockbench eval --ecu c` on the full
    suite."""
    x = campaign_inputs("full-099", 30.0)
    assert x[:, 16:20].any()  # with its ride heights
    rows = _rows(x, -1)
    core = compare(driver, [rows[0], "C", *rows[1:]])
    assert max(core.estimator.spread_uq15) > 32767 or max(core.estimator.h_ema_uq15) > 32767


def test_the_stored_memory_words_are_the_pythons_and_bad_ones_are_refused(driver) -> None:
    """`sb_nvm_store_words` writes what `EcuCore.dtc_snapshot` writes (after a confirmed,
    frozen DTC), and `sb_nvm_load_words` accepts and refuses what `EcuCore(dtc_snapshot=)`
    does: the memory itself, its event-memory part alone, and one damaged word at a time;
    an accepted memory drives on the same in both."""
    from ecu.core.dtc import SNAPSHOT_WORDS

    sc = Scenario(road_class="C", speed_kph=80.0, duration_s=100.0, seed=4, model="full",
                  sensor="mems", health=(0.6, 1.0, 0.9, 1.0), friction_n=40.0)
    rows = _rows(plant_inputs(sc), 80 * 128)
    part = python_core(rows)
    fl = dtc_index(DtcKind.DAMPER, 0)
    assert part.dtc.status_u8[fl] & CDTC and part.freeze.first[fl] is not None
    good = list(part.dtc_snapshot())
    deb = part.dtc.config.kinds[DtcKind.DAMPER].debounce
    ff0 = SNAPSHOT_WORDS + 3 + fl * 31  # the FL damper DTC's freeze-frame entry
    bad = {
        "short": good[:-1], "long": good + [0], "dtc version": [2, *good[1:]],
        "ignition 2": good[:2] + [2] + good[3:],
    }

    def with_word(i: int, v: int) -> list[int]:
        w = list(good)
        w[i] = v
        return w

    bad.update({
        "status 256": with_word(3, 256),
        "debounce below the pass threshold": with_word(4, deb.pass_threshold - 1),
        "debounce above the fail threshold": with_word(4, deb.fail_threshold + 1),
        "aging -1": with_word(7, -1), "ff version": with_word(SNAPSHOT_WORDS, 9),
        "ff cycles 65536": with_word(SNAPSHOT_WORDS + 2, 65536),
        "occurrences 0 with records": with_word(ff0, 0),
        "occurrences 256": with_word(ff0, 256), "present 2": with_word(ff0 + 1, 2),
        "first record dropped": with_word(ff0 + 1, 0),
        "tick 2**32": with_word(ff0 + 3, 1 << 32), "speed -2": with_word(ff0 + 4, -2),
        "trusted 2": with_word(ff0 + 12, 2), "ride 2048": with_word(ff0 + 15, 2048),
        "state 256": with_word(ff0 + 16 + 4, 256),
    })
    script: list = [*rows[:2000], "S"]
    for words in bad.values():
        script += [("W", words), *rows[:50]]
    script += [("W", good), *rows[:400], "S", ("W", good[:SNAPSHOT_WORDS]), *rows[:400]]
    core = compare(driver, script)
    assert core.freeze.first[fl] is None  # the last memory had no freeze frames
    for name, words in bad.items():  # every damaged memory is one the Python refuses
        with pytest.raises(ValueError):
            EcuCore(CAL, dtc_snapshot=tuple(words))
            pytest.fail(f"the Python accepted the memory with {name}")
