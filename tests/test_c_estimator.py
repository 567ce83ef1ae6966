"""c/shockbench_estimator.h against ecu/core/estimator.DamperEstimator: every state word of
both (filters, velocity estimate, normal equations and their shifts, ride-height means,
loads, healths, confidences, verdicts, states, saturation counters) after every 100 ticks,
compiled with -fsanitize=undefined (any signed overflow or bad shift fails the run), on
plant drives that reach OK, WORN, ROAD_TOO_ROUGH and NO_VERDICT_LOAD, and on random
full-scale, missing, flat-topped and ride-height inputs."""

from __future__ import annotations

import random

import numpy as np
import pytest

from ecu.calibration_c import calibration_to_c_header
from ecu.calibration_io import load_calibration
from ecu.core.estimator import NO_VERDICT_LOAD, OK, ROAD_TOO_ROUGH, WORN, DamperEstimator
from plant.scenario import Scenario
from plant.sim import run
from tests.c_build import build_driver, needs_cc, run_driver
from tests.c_estimator_dump import C_DUMP, python_dump
from tests.estimator_drive import ecu_inputs

pytestmark = needs_cc

CAL = load_calibration()
DUMP_TICKS = 100

DRIVER = r"""
#include <inttypes.h>
#include <stdio.h>
#include <stdint.h>
#include "shockbench_calibration.h"
#include "shockbench_estimator.h"

static sb_est_t est;

@C_DUMP@

int main(void) {
    const shockbench_calibration_t *cal = &SHOCKBENCH_CALIBRATION;
    int f[4], v[24], c, i, dump_flag;
    int16_t body[4], wheel[4], ride[4];
    uint8_t ok[4], fresh[4], fitted[4];
    if (scanf("%d %d %d %d", &f[0], &f[1], &f[2], &f[3]) != 4) return 2;
    for (c = 0; c < 4; c++) fitted[c] = (uint8_t)f[c];
    if (sb_est_init(&est, cal, fitted) != 0) return 3;
    for (;;) {
        for (i = 0; i < 24; i++) if (scanf("%d", &v[i]) != 1) return 0;
        if (scanf("%d", &dump_flag) != 1) return 2;
        for (c = 0; c < 4; c++) {
            body[c] = (int16_t)v[c];
            wheel[c] = (int16_t)v[4 + c];
            ok[c] = (uint8_t)v[8 + c];
            ride[c] = (int16_t)v[12 + c];
            fresh[c] = (uint8_t)v[16 + c];
            est.ride_trusted[c] = (uint8_t)v[20 + c];
        }
        sb_est_step(&est, cal, body, wheel, ok, ride, fresh);
        if (dump_flag) { dump_est(&est, cal); printf("\n"); }
    }
}
"""


@pytest.fixture(scope="module")
def driver(tmp_path_factory: pytest.TempPathFactory):
    tmp = tmp_path_factory.mktemp("c_estimator")
    (tmp / "shockbench_calibration.h").write_text(calibration_to_c_header(CAL))
    return build_driver(DRIVER.replace("@C_DUMP@", C_DUMP), tmp, "estimator_driver",
                        include=tmp)


def compare(driver, inputs: np.ndarray, trusted: np.ndarray,
            fitted: tuple[bool, ...] = (True,) * 4) -> DamperEstimator:
    """Run both over `inputs` (n, 20: body, wheel, ok, ride, fresh) and `trusted` (n, 4);
    assert equal dumps every DUMP_TICKS ticks and at the end. Returns the Python estimator."""
    n = inputs.shape[0]
    est = DamperEstimator(CAL, fitted)
    rows = inputs.tolist()
    tr = trusted.astype(bool).tolist()
    lines = [" ".join(str(int(f)) for f in fitted)]
    expected: list[tuple[int, list[int]]] = []
    for k in range(n):
        r = rows[k]
        dump = (k + 1) % DUMP_TICKS == 0 or k == n - 1
        lines.append(" ".join(map(str, r)) + " " + " ".join(str(int(t)) for t in tr[k])
                     + (" 1" if dump else " 0"))
        est.ride_trusted = list(tr[k])
        est.step(tuple(r[0:4]), tuple(r[4:8]), tuple(bool(x) for x in r[8:12]),
                 tuple(r[12:16]), tuple(bool(x) for x in r[16:20]))
        if dump:
            expected.append((k + 1, python_dump(est)))
    got = run_driver(driver, "\n".join(lines) + "\n")
    assert len(got) == len(expected)
    for (tick, want), line in zip(expected, got, strict=True):
        have = [int(x) for x in line.split()]
        if have != want:
            i = next(j for j, (a, b) in enumerate(zip(have, want, strict=True)) if a != b)
            pytest.fail(f"tick {tick}: dump word {i} is {have[i]} in C, {want[i]} in Python")
    return est


def plant_inputs(sc: Scenario) -> np.ndarray:
    """The ECU's input of a plant run (ride heights where the car has them), (n, 20)."""
    return ecu_inputs(run(sc))


def test_worn_and_healthy_dampers_on_a_class_c_drive(driver) -> None:
    sc = Scenario(road_class="C", speed_kph=70.0, duration_s=150.0, seed=3, model="full",
                  sensor="mems", health=(1.0, 0.6, 0.9, 0.7), friction_n=50.0)
    x = plant_inputs(sc)
    est = compare(driver, x, np.ones((x.shape[0], 4), bool))
    assert est.state[1] == WORN and est.state[3] == WORN
    assert est.state[0] == OK


def test_a_heavy_front_resting_on_its_stop(driver) -> None:
    sc = Scenario(road_class="B", speed_kph=60.0, duration_s=120.0, seed=5, model="full",
                  sensor="mems", health=(0.7, 1.0, 1.0, 1.0), load_kg=(700.0, 700.0, 480.0, 480.0),
                  friction_n=100.0)
    x = plant_inputs(sc)
    est = compare(driver, x, np.ones((x.shape[0], 4), bool))
    assert NO_VERDICT_LOAD in est.state[:2] or WORN in est.state[:2]
    assert any(est._hinge_raw(c) for c in (0, 1)) or any(est.rh_n_u16)


def test_a_rough_road_that_clips_the_wheel_sensors(driver) -> None:
    sc = Scenario(road_class="E", speed_kph=90.0, duration_s=60.0, seed=7, model="full",
                  sensor="mems", health=(0.9, 0.9, 0.9, 0.9))
    x = plant_inputs(sc)
    est = compare(driver, x, np.ones((x.shape[0], 4), bool))
    assert ROAD_TOO_ROUGH in est.state
    assert any(s.count_u16 for s in est.sat) or max(est.rough_hold) > 0


def test_random_pathological_inputs_with_an_unfitted_corner(driver) -> None:
    """Full-scale and random counts, lost samples, flat tops, random ride heights and trust,
    on a car whose RR corner is not fitted."""
    rng = random.Random(11)
    n = 6000
    rows = []
    trusted = []
    level = [0, 0, 0, 0, 0, 0, 0, 0]
    for k in range(n):
        if k % 500 == 0:
            mode = rng.choice(("noise", "full", "flat", "drift"))
        row = []
        for s in range(8):
            if mode == "full":
                v = rng.choice((32767, -32768, 32767, rng.randint(-32768, 32767)))
            elif mode == "flat":
                v = level[s] if rng.random() < 0.9 else rng.randint(-32768, 32767)
            elif mode == "drift":
                level[s] = max(-32768, min(32767, level[s] + rng.randint(-300, 300)))
                v = level[s]
            else:
                v = rng.randint(-3000, 3000) + (2048 if s < 4 else 0)
            level[s] = v if mode != "drift" else level[s]
            row.append(v)
        ok = [int(rng.random() > 0.02) for _ in range(4)]
        ride = [rng.randint(-2047, 2046) if rng.random() < 0.5 else rng.randint(-100, 600)
                for _ in range(4)]
        fresh = [int(k % 4 == c) for c in range(4)]
        rows.append(row + ok + ride + fresh)
        trusted.append([rng.random() > 0.1 for _ in range(4)] if k % 1000 < 800 else [True] * 4)
    est = compare(driver, np.array(rows, np.int64), np.array(trusted, bool),
                  fitted=(True, True, True, False))
    assert any(s.count_u16 for s in est.sat)


def test_a_changed_word_is_found(driver, tmp_path) -> None:
    """The comparison itself can fail: a Python estimator whose friction gain differs by one
    LSB disagrees with the C within the first seconds."""
    import dataclasses

    sc = Scenario(road_class="C", speed_kph=70.0, duration_s=20.0, seed=3, model="full",
                  sensor="mems", health=(1.0, 1.0, 1.0, 1.0))
    x = plant_inputs(sc)
    global CAL
    saved = CAL
    CAL = dataclasses.replace(saved, fric_gain_q16=saved.fric_gain_q16 + 1)
    try:
        with pytest.raises(pytest.fail.Exception, match="dump word"):
            compare(driver, x, np.ones((x.shape[0], 4), bool))
    finally:
        CAL = saved
