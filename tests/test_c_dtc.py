"""c/shockbench_dtc.h against ecu/core/dtc.DtcManager: the same status bytes, debounce
counters, cycle counters, ignition, lamp, damper enable conditions and testFailed rises after
every operation of random report sequences (steps, single reports, ignition edges, operation
cycles, clears of all or one DTC, power-ups, ControlDTCSetting off / on), with the default
and with random configurations; built with -fsanitize=undefined, so a signed overflow fails
the run."""

from __future__ import annotations

import random
from pathlib import Path

from ecu.core.dtc import (
    N_CORNERS,
    N_DTC,
    SENSOR_KINDS,
    CycleParams,
    DebounceParams,
    DtcConfig,
    DtcKind,
    DtcManager,
    KindParams,
    default_config,
)
from tests.c_build import build_driver, needs_cc, run_driver

pytestmark = needs_cc

DRIVER = r"""
#include <stdio.h>
#include "shockbench_dtc.h"

static sb_dtc_t m;
static sb_dtc_config_t cfg;

static void print_state(void) {
    int i, c, rises[SB_N_DTC], n;
    for (i = 0; i < SB_N_DTC; i++) printf("%u ", m.status_u8[i]);
    for (i = 0; i < SB_N_DTC; i++) printf("%d ", m.debounce_s16[i]);
    for (i = 0; i < SB_N_DTC; i++) printf("%u ", m.failed_cycles_u8[i]);
    for (i = 0; i < SB_N_DTC; i++) printf("%u ", m.healing_cycles_u8[i]);
    for (i = 0; i < SB_N_DTC; i++) printf("%u ", m.aging_cycles_u8[i]);
    printf("%u %u %d", m.ignition_on, m.dtc_setting_on, sb_dtc_amber_lamp(&m));
    for (c = 0; c < SB_DTC_CORNERS; c++) printf(" %d", sb_dtc_damper_enabled(&m, &cfg, c));
    n = sb_dtc_take_tf_rises(&m, rises);
    printf(" |");
    for (i = 0; i < n; i++) printf(" %d", rises[i]);
    printf("\n");
}

static int read_u8s(uint8_t *out, int n) {
    int i, v;
    for (i = 0; i < n; i++) {
        if (scanf("%d", &v) != 1) return 0;
        out[i] = (uint8_t)v;
    }
    return 1;
}

int main(void) {
    char op[2];
    int k, a, b;
    if (scanf("%1s", op) != 1) return 2;
    if (op[0] == 'D') {
        sb_dtc_default_config(&cfg);
    } else {
        for (k = 0; k < SB_DTC_KINDS; k++) {
            int v[12], j;
            for (j = 0; j < 12; j++) if (scanf("%d", &v[j]) != 1) return 2;
            cfg.debounce[k].inc_step = (int16_t)v[0];
            cfg.debounce[k].dec_step = (int16_t)v[1];
            cfg.debounce[k].fail_threshold = (int16_t)v[2];
            cfg.debounce[k].pass_threshold = (int16_t)v[3];
            cfg.debounce[k].jump_down = (uint8_t)v[4];
            cfg.debounce[k].jump_down_value = (int16_t)v[5];
            cfg.debounce[k].jump_up = (uint8_t)v[6];
            cfg.debounce[k].jump_up_value = (int16_t)v[7];
            cfg.cycles[k].confirm_cycles = (uint8_t)v[8];
            cfg.cycles[k].heal_cycles = (uint8_t)v[9];
            cfg.cycles[k].age_cycles = (uint8_t)v[10];
            cfg.cycles[k].warning_indicator = (uint8_t)v[11];
        }
        if (scanf("%d", &a) != 1) return 2;
        cfg.damper_requires_sensor_tests_complete = (uint8_t)a;
    }
    sb_dtc_init(&m);
    print_state();
    while (scanf("%1s", op) == 1) {
        if (op[0] == 'S') {
            uint8_t damper[4], sensors[4][SB_N_SENSOR_KINDS], load[4], ride[4];
            if (!read_u8s(damper, 4) || !read_u8s(&sensors[0][0], 4 * SB_N_SENSOR_KINDS) ||
                !read_u8s(load, 4) || !read_u8s(ride, 4)) return 2;
            sb_dtc_step(&m, &cfg, damper, (const uint8_t (*)[SB_N_SENSOR_KINDS])sensors,
                        load, ride);
        } else if (op[0] == 'R') {
            if (scanf("%d %d", &a, &b) != 2) return 2;
            if (sb_dtc_report(&m, &cfg, a, b) != 0) return 3;
        } else if (op[0] == 'I') {
            if (scanf("%d", &a) != 1) return 2;
            sb_dtc_set_ignition(&m, &cfg, a);
        } else if (op[0] == 'C') {
            sb_dtc_start_operation_cycle(&m, &cfg);
        } else if (op[0] == 'X') {
            if (scanf("%d", &a) != 1) return 2;
            sb_dtc_clear(&m, a);
        } else if (op[0] == 'P') {
            sb_dtc_power_up(&m, &cfg);
        } else if (op[0] == 'T') {
            if (scanf("%d", &a) != 1) return 2;
            m.dtc_setting_on = (uint8_t)a;
        } else if (op[0] == 'G') {
            for (k = 0; k < SB_DTC_KINDS; k++) {
                const sb_debounce_t *d = &cfg.debounce[k];
                const sb_cycles_t *y = &cfg.cycles[k];
                printf("%d %d %d %d %u %d %u %d %u %u %u %u ", d->inc_step, d->dec_step,
                       d->fail_threshold, d->pass_threshold, d->jump_down, d->jump_down_value,
                       d->jump_up, d->jump_up_value, y->confirm_cycles, y->heal_cycles,
                       y->age_cycles, y->warning_indicator);
            }
            printf("%u\n", cfg.damper_requires_sensor_tests_complete);
            continue;
        } else {
            return 2;
        }
        print_state();
    }
    return 0;
}
"""


def _config_words(cfg: DtcConfig) -> list[int]:
    out: list[int] = []
    for kp in cfg.kinds:
        d, y = kp.debounce, kp.cycles
        out += [d.inc_step, d.dec_step, d.fail_threshold, d.pass_threshold, int(d.jump_down),
                d.jump_down_value, int(d.jump_up), d.jump_up_value, y.confirm_cycles,
                y.heal_cycles, y.age_cycles, int(y.warning_indicator)]
    return out + [int(cfg.damper_requires_sensor_tests_complete)]


def _state(m: DtcManager) -> str:
    enabled = " ".join(str(int(m.damper_enabled(c))) for c in range(N_CORNERS))
    rises = "".join(f" {i}" for i in m.take_tf_rises())
    words = (m.status_u8 + m.debounce_s16 + m.failed_cycles_u8 + m.healing_cycles_u8
             + m.aging_cycles_u8)
    return (" ".join(str(v) for v in words)
            + f" {int(m.ignition_on)} {int(m.dtc_setting_on)} {int(m.amber_lamp())} "
            + enabled + " |" + rises)


def _random_config(rng: random.Random) -> DtcConfig:
    kinds = []
    for _ in DtcKind:
        fail = rng.choice((1, 2, 3, 5, 20, 200, 32767))
        pas = -rng.choice((1, 2, 3, 5, 20, 200, 32768))
        jd = rng.random() < 0.5
        ju = rng.random() < 0.3
        inner = (pas + 1, fail - 1)
        jdv = rng.randint(*inner) if inner[0] <= inner[1] else 0
        juv = rng.randint(*inner) if inner[0] <= inner[1] else 0
        jd, ju = jd and inner[0] <= inner[1], ju and inner[0] <= inner[1]
        heal = rng.randint(1, 4)
        kinds.append(KindParams(
            DebounceParams(rng.choice((1, 2, 4, 32767)), rng.choice((1, 3, 32767)), fail, pas,
                           jd, jdv if jd else 0, ju, juv if ju else 0),
            CycleParams(rng.randint(1, 3), heal, rng.randint(heal, 6), rng.random() < 0.8)))
    return DtcConfig(tuple(kinds), damper_requires_sensor_tests_complete=rng.random() < 0.7)


def _sequence(rng: random.Random, n_ops: int) -> list[tuple[str, tuple[int, ...]]]:
    """Random operations; each channel leans to pass or fail for a while (so DTCs confirm,
    heal and age), with not-complete ticks and qualified results mixed in."""
    lean = [rng.random() for _ in range(N_DTC)]
    ops: list[tuple[str, tuple[int, ...]]] = []

    def result(i: int) -> int:
        u = rng.random()
        if u < 0.25:
            return 0
        if u < 0.3:
            return rng.choice((3, 4))
        return 2 if rng.random() < lean[i] else 1

    for _ in range(n_ops):
        u = rng.random()
        if u < 0.8:
            damper = [result(c) for c in range(N_CORNERS)]
            sensors = [result(int(k) * N_CORNERS + c) for c in range(N_CORNERS)
                       for k in SENSOR_KINDS]
            load = [result(int(DtcKind.LOAD) * N_CORNERS + c) for c in range(N_CORNERS)]
            ride = [result(int(DtcKind.RIDE_HEIGHT) * N_CORNERS + c) for c in range(N_CORNERS)]
            ops.append(("S", (*damper, *sensors, *load, *ride)))
        elif u < 0.86:
            i = rng.randrange(N_DTC)
            ops.append(("R", (i, result(i))))
        elif u < 0.93:
            ops.append(("C", ()))
        elif u < 0.96:
            ops.append(("I", (rng.randint(0, 1),)))
        elif u < 0.975:
            ops.append(("X", (rng.randrange(-1, N_DTC),)))
        elif u < 0.985:
            ops.append(("T", (int(rng.random() < 0.6),)))  # ControlDTCSetting
        else:
            ops.append(("P", ()))
        if rng.random() < 0.01:
            lean = [rng.random() for _ in range(N_DTC)]
    return ops


def _python(cfg: DtcConfig, ops: list[tuple[str, tuple[int, ...]]]) -> list[str]:
    m = DtcManager(cfg)
    out = [_state(m)]
    for op, args in ops:
        if op == "S":
            d, rest = list(args[:4]), args[4:]
            sensors = [tuple(rest[8 * c: 8 * c + 8]) for c in range(N_CORNERS)]
            m.step(d, sensors, list(rest[32:36]), list(rest[36:40]))
        elif op == "R":
            m.report(args[0], args[1])
        elif op == "C":
            m.start_operation_cycle()
        elif op == "I":
            m.set_ignition(bool(args[0]))
        elif op == "X":
            m.clear(None if args[0] < 0 else args[0])
        elif op == "P":
            m = DtcManager(cfg, snapshot=m.snapshot())
        elif op == "T":
            m.dtc_setting_on = bool(args[0])
        out.append(_state(m))
    return out


def _stdin(header: str, ops: list[tuple[str, tuple[int, ...]]]) -> str:
    return header + "\n" + "\n".join(op + "".join(f" {v}" for v in args)
                                     for op, args in ops) + "\n"


def test_the_default_configuration_is_pythons(tmp_path: Path) -> None:
    binary = build_driver(DRIVER, tmp_path, "dtc")
    lines = run_driver(binary, "D\nG\n")
    assert [int(v) for v in lines[1].split()] == _config_words(default_config())


def test_random_sequences_match_the_python_state_for_state(tmp_path: Path) -> None:
    binary = build_driver(DRIVER, tmp_path, "dtc")
    rng = random.Random(14229)
    confirmed = aged = healed = rises = 0
    for seq in range(24):
        cfg = default_config() if seq < 8 else _random_config(rng)
        ops = _sequence(rng, 700)
        header = "D" if seq < 8 else "K " + " ".join(str(v) for v in _config_words(cfg))
        c_lines = run_driver(binary, _stdin(header, ops))
        py_lines = _python(cfg, ops)
        assert len(c_lines) == len(py_lines) == len(ops) + 1
        for k, (c, p) in enumerate(zip(c_lines, py_lines, strict=True)):
            assert c == p, f"sequence {seq}, after op {k} {ops[k - 1] if k else 'init'}"
        for line in py_lines:
            words = [int(v) for v in line.split("|")[0].split()]
            status = words[:N_DTC]
            aging = words[4 * N_DTC: 5 * N_DTC]
            confirmed += sum(1 for s in status if s & 0x08)
            healed += sum(1 for s in status if s & 0x08 and not s & 0x80)
            aged += sum(1 for a in aging if a)
            rises += len(line.split("|")[1].split())
    # the sequences reach what the comparison is about: confirmations, healing, aging
    assert confirmed > 1000 and healed > 100 and aged > 100 and rises > 100
