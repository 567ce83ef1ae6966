"""The damper-health estimator on the project's own plant (plant.sim.run, MEMS sensors).

The expectation is the plant's ground truth (the health each damper was built with), not a
recorded ECU result. Fast cases run by default; the campaign grid is @pytest.mark.slow.
"""

from __future__ import annotations

import dataclasses
from functools import cache
from typing import NamedTuple

import numpy as np
import pytest

from ecu.calibration_io import load_calibration
from ecu.core.calibration import Calibration
from ecu.core.dtc import CDTC, DTC_CODES, TF
from ecu.core.estimator import NO_VERDICT_LOAD, OK, ROAD_TOO_ROUGH, WORN, DamperEstimator
from ecu.core.pipeline import CoreInput, EcuCore
from plant.scenario import Scenario
from plant.sim import run

CAL = load_calibration()
FS = 200


@cache
def _sim(road: str, kph: float, dur_s: float, health: tuple[float, ...], seed: int = 1,
         model: str = "full", load: tuple[float, ...] | None = None,
         friction_n: float = 50.0) -> tuple[np.ndarray, np.ndarray]:
    r = run(Scenario(road_class=road, speed_kph=kph, duration_s=dur_s, seed=seed, model=model,
                     sensor="mems", health=health, load_kg=load, friction_n=friction_n))
    body = np.stack([r.body_raw[c] for c in r.corners], 1)
    wheel = np.stack([r.wheel_raw[c] for c in r.corners], 1)
    return body, wheel


class _Trace(NamedTuple):
    """After every 1 s window: states, smoothed health (fraction), load estimates (kg) and
    the near-stop time fraction (Q15)."""

    states: np.ndarray
    health: np.ndarray
    loads: np.ndarray
    stop_frac: np.ndarray


def _estimate_all(body: np.ndarray, wheel: np.ndarray, cal: Calibration = CAL) -> _Trace:
    est = DamperEstimator(cal)
    ok = (True,) * 4
    rows: list[list[list[float]]] = [[], [], [], []]
    for n, (b, w) in enumerate(zip(body.tolist(), wheel.tolist(), strict=True)):
        est.step(tuple(b), tuple(w), ok)
        if (n + 1) % FS == 0:
            rows[0].append(list(est.state))
            rows[1].append([h / 32768 for h in est.h_ema_uq15])
            rows[2].append(list(est.ms_est_kg))
            rows[3].append(list(est.stop_frac_q15))
    return _Trace(*(np.array(r) for r in rows))


def _estimate(body: np.ndarray, wheel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """States and smoothed health (fraction) after every 1 s window."""
    t = _estimate_all(body, wheel)
    return t.states, t.health


def _check_verdicts(states: np.ndarray, health: np.ndarray, truth: tuple[float, ...],
                    tol: float = 0.06, undecided: tuple[int, ...] = ()) -> None:
    """No WORN for h >= 0.9, WORN at the end for h <= 0.75 (except the `undecided` corners:
    OK is accepted there), and every final OK/WORN estimate within `tol` of the truth."""
    for c, h in enumerate(truth):
        if h >= 0.9:
            assert not (states[:, c] == WORN).any(), f"false WORN at corner {c} (h={h})"
        if h <= 0.75 and c in undecided:
            assert states[-1, c] in (OK, WORN), f"corner {c} (h={h}): {states[-1, c]}"
        elif h <= 0.75:
            assert states[-1, c] == WORN, f"corner {c} (h={h}) not WORN: {states[-1, c]}"
        if states[-1, c] in (OK, WORN):
            assert abs(health[-1, c] - h) < tol, f"corner {c}: {health[-1, c]:.3f} vs {h}"


def test_full_vehicle_worn_and_healthy_corners_class_c() -> None:
    truth = (0.7, 1.0, 0.9, 0.7)
    states, health = _estimate(*_sim("C", 60.0, 150.0, truth))
    _check_verdicts(states, health, truth)


def test_full_vehicle_class_b_fast_verdicts() -> None:
    """RL (h = 0.75, rear at its 480 kg design load) reads 0.765 and its load 476 kg: the
    WORN decision's 507 kg rescaling lifts that to 0.81, so OK is accepted there (the
    strict xfail below keeps the gap visible)."""
    truth = (1.0, 0.7, 0.75, 0.9)
    states, health = _estimate(*_sim("B", 80.0, 150.0, truth, seed=3, friction_n=50.0))
    _check_verdicts(states, health, truth, tol=0.1, undecided=(2,))


@pytest.mark.xfail(strict=True, reason="known gap: a rear at its design load with h = 0.75 "
                   "read correctly is lifted above 0.80 by the 507 kg WORN reference, the "
                   "price of no false alarm on heavy rears near their stop (docs/estimator.md)")
def test_rear_at_design_load_with_h_075_is_worn() -> None:
    truth = (1.0, 0.7, 0.75, 0.9)
    states, _ = _estimate(*_sim("B", 80.0, 150.0, truth, seed=3, friction_n=50.0))
    assert states[-1, 2] == WORN


@pytest.mark.xfail(strict=True, reason="known gap: on smooth class B roads the front h is "
                   "biased low by 0.05-0.10 (docs/estimator.md, Status)")
def test_full_vehicle_class_b_fast_health_error() -> None:
    truth = (1.0, 0.7, 0.75, 0.9)
    states, health = _estimate(*_sim("B", 80.0, 150.0, truth, seed=3, friction_n=50.0))
    _check_verdicts(states, health, truth, tol=0.06)


def test_full_vehicle_class_b_with_150n_friction() -> None:
    """Friction stick stiffens the spring term (load reads ~420 kg for 566 kg) and biased
    h low by 0.10-0.15; the load-floor rescaling (h * 500 kg / ms_est) removes most of it."""
    truth = (1.0, 0.9, 0.9, 1.0)
    states, health = _estimate(*_sim("B", 40.0, 150.0, truth, seed=5, friction_n=150.0))
    _check_verdicts(states, health, truth)


def test_heavy_front_with_friction_reads_low_but_never_worn() -> None:
    """600 kg front, 100 N friction, class C: FL (h = 0.9) reads 0.76-0.80 for the first
    minute (spring term stiffened, load estimate ~470 kg). It was a false WORN before the
    WORN decision required h rescaled to 540 kg to be worn as well."""
    truth = (0.9, 0.7, 0.75, 1.0)
    states, _ = _estimate(*_sim("C", 70.0, 120.0, truth, seed=14,
                                load=(600.0, 600.0, 480.0, 480.0), friction_n=100.0))
    assert not (states[:, 0] == WORN).any() and not (states[:, 3] == WORN).any()
    assert states[-1, 1] == WORN
    assert states[-1, 2] in (OK, WORN)  # rear h = 0.75 at design load: see the xfail above


def test_620kg_front_with_100n_friction_is_no_false_worn() -> None:
    """h = 0.9 everywhere, 620 kg front, 100 N friction, class B: the spring term is
    stiffened by the friction stick (load reads ~540 kg) and h by the same factor (~0.79).
    With the WORN decision rescaled to 540 kg both fronts were a false WORN; at 560 kg not."""
    truth = (0.9, 0.9, 0.9, 0.9)
    states, _ = _estimate(*_sim("B", 60.0, 200.0, truth, seed=501,
                                load=(620.0, 620.0, 480.0, 480.0), friction_n=100.0))
    assert not (states == WORN).any()


def test_class_d_at_40_kph_gets_verdicts_not_road_too_rough() -> None:
    """Class D, 40 km/h, 500 kg front: the soft stage of the bumpstop is touched often.
    Gating at first contact (27 mm) gave ROAD_TOO_ROUGH on all four corners from the
    start; gating at 40 mm both worn fronts are confirmed (3 consecutive WORN windows, the
    DTC then stays confirmed even if the road later turns ROAD_TOO_ROUGH) and the healthy
    rear stays OK."""
    truth = (0.6, 0.5, 0.95, 0.75)
    states, health = _estimate(*_sim("D", 40.0, 200.0, truth, seed=123,
                                     load=(500.0, 500.0, 480.0, 480.0), friction_n=0.0))
    for c in (0, 1):
        worn = (states[:, c] == WORN).astype(int)
        assert (np.convolve(worn, np.ones(3, int), "valid") >= 3).any(), f"corner {c}"
        last = np.flatnonzero(worn)[-1]
        assert abs(health[last, c] - truth[c]) < 0.05
    assert not (states[:, 2] == WORN).any() and states[-1, 2] == OK
    assert abs(health[-1, 2] - truth[2]) < 0.05


def test_quarter_car_model() -> None:
    truth = (0.7, 1.0, 1.0, 0.9)
    states, health = _estimate(*_sim("C", 60.0, 150.0, truth, model="quarter"))
    _check_verdicts(states, health, truth)


def test_log_starting_while_driving_needs_no_standstill() -> None:
    truth = (0.7, 1.0, 1.0, 0.9)
    body, wheel = _sim("C", 60.0, 170.0, truth)
    start = 40 * FS  # the ECU wakes up 40 s into the drive
    states, health = _estimate(body[start:], wheel[start:])
    _check_verdicts(states, health, truth)


def test_a_wrong_load_in_the_stop_gate_cannot_lock_the_axles_out() -> None:
    """A gate load far above the truth (noise-only solves at a standstill left up to 5318 kg
    in campaign run full-019) moves the stop gate past the stop: every sample is dropped, so
    the load could never be re-estimated and the corners stayed ROAD_TOO_ROUGH. The gate's
    load relaxes towards the design load in each period that drops everything."""
    truth = (0.7, 1.0, 1.0, 0.9)
    body, wheel = _sim("C", 60.0, 170.0, truth)
    est = DamperEstimator(CAL)
    ok = (True,) * 4
    states, health = [], []
    for n, (b, w) in enumerate(zip(body.tolist(), wheel.tolist(), strict=True)):
        if n == 40 * FS:
            assert min(est.n_est) >= CAL.load_gate_min_est  # the gate uses its load
            est.ms_gate_kg = [4000] * 4
        est.step(tuple(b), tuple(w), ok)
        if (n + 1) % FS == 0:
            states.append(list(est.state))
            health.append([h / 32768 for h in est.h_ema_uq15])
    states_a = np.array(states)
    assert (states_a[41:50] == ROAD_TOO_ROUGH).all()  # the wrong load shuts the gate at first
    _check_verdicts(states_a, np.array(health), truth)


def test_a_worn_front_stiffened_on_its_stop_is_judged_worn_never_ok() -> None:
    """650 kg fronts rest 1 mm into their bumpstop: the load reads ~350 kg, below ms_min
    (430). Such a corner is judged only for WORN, against the stiffened-corner reference
    (680 kg, which keeps h = 0.9 OK up to 765 kg): the h = 0.5 front is WORN, the h = 0.9
    front never, and no corner is OK while its load reads below ms_min. With the band
    closed (ms_stiff_min_kg = ms_min_kg, as before) the worn front gets no verdict."""
    truth = (0.5, 0.9, 1.0, 0.7)
    body, wheel = _sim("C", 60.0, 200.0, truth, seed=5, load=(650.0, 650.0, 480.0, 480.0))
    states, _, loads, _ = _estimate_all(body, wheel)
    assert CAL.ms_stiff_min_kg[0] <= loads[-1, 0] < CAL.ms_min_kg[0]  # the stiffened band
    worn = (states[:, 0] == WORN).astype(int)
    assert (np.convolve(worn, np.ones(3, int), "valid") >= 3).any() and states[-1, 0] == WORN
    assert not (states[:, 1] == WORN).any()
    assert not ((states == OK) & (loads < np.array(CAL.ms_min_kg))).any()
    closed = dataclasses.replace(CAL, ms_stiff_min_kg=CAL.ms_min_kg)
    states_closed = _estimate_all(body, wheel, closed).states
    assert not (states_closed[:, 0] == WORN).any()


def test_a_worn_front_deep_on_its_stop_is_judged_worn_never_ok() -> None:
    """690 kg fronts rest deep on their bumpstop: the load reads ~250 kg, below the 340 kg
    where the stiffened band used to end. The band now reaches down to ms_stiff_min_kg
    (150 kg), still judged only for WORN against the 680 kg reference: the h = 0.5 front
    is WORN, the h = 0.9 front never (no verdict), and with the old 340 kg limit the worn
    front got no verdict at all."""
    truth = (0.5, 0.9, 1.0, 0.7)
    body, wheel = _sim("B", 70.0, 200.0, truth, load=(690.0, 690.0, 480.0, 480.0),
                       friction_n=60.0)
    states, _, loads, _ = _estimate_all(body, wheel)
    assert (CAL.ms_stiff_min_kg[0] <= loads[-1, :2]).all() and (loads[-1, :2] < 340).all()
    worn = (states[:, 0] == WORN).astype(int)
    assert (np.convolve(worn, np.ones(3, int), "valid") >= 3).any() and states[-1, 0] == WORN
    assert not (states[:, 1] == WORN).any() and states[-1, 1] == NO_VERDICT_LOAD
    assert not ((states == OK) & (loads < np.array(CAL.ms_min_kg))).any()
    old = dataclasses.replace(CAL, ms_stiff_min_kg=(340, 340, 288, 288))
    states_old = _estimate_all(body, wheel, old).states
    assert not (states_old[:, 0] == WORN).any()


def test_worn_dampers_on_a_road_that_often_reaches_the_stops_are_judged_worn_only() -> None:
    """Class D at 100 km/h: every corner is mostly near its stop 5-20 % of the time (above
    5 % the spring-damper model is not trusted). Up to 20 % (no clip) a corner
    is still judged, for WORN only and against the stricter worn_rough_q15 (0.75): the
    h = 0.5 and 0.6 corners are WORN for a while, the healthy ones never, and no corner in
    that band is OK. With the band closed (as before), nothing is judged there."""
    truth = (0.5, 0.95, 0.6, 1.0)
    body, wheel = _sim("D", 100.0, 150.0, truth, seed=2)
    states, _, _, stop_frac = _estimate_all(body, wheel)
    band = (stop_frac > CAL.rough_stop_frac_q15) & (stop_frac <= CAL.rough_worn_stop_frac_q15)
    band[: CAL.warmup_ticks // FS] = False  # INIT
    assert (band[60:].mean(axis=0) > 0.8).all()  # most of the drive after the first minute
    for c in (0, 2):
        assert ((states[:, c] == WORN) & band[:, c]).sum() >= 10, f"corner {c}"
    for c in (1, 3):
        assert not (states[:, c] == WORN).any(), f"false WORN at corner {c}"
    assert not ((states == OK) & band).any()
    assert set(np.unique(states[band])) <= {WORN, ROAD_TOO_ROUGH}
    closed = dataclasses.replace(CAL, rough_worn_stop_frac_q15=CAL.rough_stop_frac_q15)
    states_closed = _estimate_all(body, wheel, closed).states
    assert not (states_closed == WORN).any()


def test_heavy_front_on_its_bumpstop_gets_no_verdict_never_a_false_one() -> None:
    truth = (1.0, 0.9, 0.7, 1.0)
    states, _ = _estimate(*_sim("C", 60.0, 150.0, truth, load=(700.0, 700.0, 480.0, 480.0)))
    for c in (0, 1):  # 700 kg front rests on its soft bumpstop
        assert not (states[:, c] == WORN).any()
        assert states[-1, c] in (NO_VERDICT_LOAD, ROAD_TOO_ROUGH, OK)
    assert states[-1, 2] == WORN  # the light rear axle is still judged
    assert not (states[:, 3] == WORN).any()


def test_ecu_core_confirms_service_damper_dtc_only_for_the_worn_corner() -> None:
    truth = (0.7, 1.0, 0.9, 0.7)
    body, wheel = _sim("C", 60.0, 150.0, truth)
    core = EcuCore(CAL)
    out = None
    for n, (b, w) in enumerate(zip(body.tolist(), wheel.tolist(), strict=True)):
        out = core.step(CoreInput(n, tuple(b), tuple(w), (True,) * 4, 60 * 128))  # type: ignore[arg-type]
    assert out is not None
    damper = [out.dtc_status[i] for i in range(4)]  # DAMPER kind = table index 0..3
    assert damper[0] & CDTC and damper[3] & CDTC and out.amber_lamp
    assert not damper[1] & (TF | CDTC) and not damper[2] & (TF | CDTC)
    assert len(out.dtc_status) == len(DTC_CODES)


# --------------------------------------------------------------------------- slow grid
_HEALTHS = (1.0, 0.9, 0.75, 0.7)


def _grid(n: int) -> list[tuple[str, float, tuple[float, ...], float, float, int]]:
    rng = np.random.default_rng(0)
    out = []
    for k in range(n):
        out.append(("BCD"[k % 3], float((40, 70, 100)[(k // 3) % 3]),
                    tuple(float(x) for x in rng.choice(_HEALTHS, 4)),
                    float(rng.choice([500, 540, 566, 600, 640])),
                    float(rng.choice([0, 50, 100, 150])), k + 10))
    return out


@cache
def _campaign() -> tuple[tuple[tuple[str, float, float, float, int, float], ...],
                         tuple[float, ...], int, int]:
    """(false WORN cases, |h error| where OK/WORN, worn corners confirmed, worn corners)."""
    false_worn, errors = [], []
    n_worn = n_confirmed = 0
    for road, kph, truth, load, fric, seed in _grid(16):
        states, health = _estimate(*_sim(road, kph, 200.0, truth, seed=seed,
                                         load=(load, load, 480.0, 480.0), friction_n=fric))
        for c, h in enumerate(truth):
            if h >= 0.9 and (states[:, c] == WORN).any():
                false_worn.append((road, kph, load, fric, c, h))
            if h <= 0.75:
                n_worn += 1
                worn = (states[:, c] == WORN).astype(int)
                n_confirmed += bool((np.convolve(worn, np.ones(3, int), "valid") >= 3).any())
            if states[-1, c] in (OK, WORN):
                errors.append(float(abs(health[-1, c] - h)))
    return tuple(false_worn), tuple(errors), n_confirmed, n_worn


@pytest.mark.slow
def test_campaign_grid_no_false_worn_and_achieved_bounds() -> None:
    """16 random runs of 200 s (classes B-D, front 500-640 kg, friction 0-150 N): no false
    WORN; achieved on the current plant (measured 2026-12-20 at 36e5510 and at 980b576
    alike): |h error| p95 0.067 (max 0.105) where OK/WORN, 18 of 37 worn corners confirmed
    (3 consecutive WORN windows; 24 with the 560 / 490 kg WORN reference of before, which
    the second simulator showed to raise false alarms on heavy corners near their stop)."""
    false_worn, errors, n_confirmed, n_worn = _campaign()
    assert not false_worn
    assert np.percentile(errors, 95) <= 0.07
    assert n_worn == 37 and n_confirmed >= 16


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="known gap: issue target p95 <= 0.05 not met (0.067; "
                   "friction 100-150 N and class D fronts, docs/estimator.md Status)")
def test_campaign_grid_issue_error_target() -> None:
    _, errors, _, _ = _campaign()
    assert np.percentile(errors, 95) <= 0.05


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="known gap: 18/37 worn corners confirmed, target 95 %; "
                   "heavy fronts and friction stiffen the spring term (NO_VERDICT_LOAD)")
def test_campaign_grid_issue_coverage_target() -> None:
    _, _, n_confirmed, n_worn = _campaign()
    assert n_confirmed >= 0.95 * n_worn
