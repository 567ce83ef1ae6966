"""The batch ECU (ecu.batch) against the streaming EcuCore, the reference implementation:
every output field of every tick must be equal, on simulated drives and on pathological
inputs (full scale, stuck channels, missing samples, operation-cycle restarts)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ecu.batch import BatchEcu, BatchOutput, run_batch
from ecu.calibration_io import load_calibration
from ecu.core.dtc import CDTC
from ecu.core.estimator import NO_VERDICT_LOAD, OK, ROAD_TOO_ROUGH, SENSOR_FAULT, WORN
from ecu.core.pipeline import CoreInput, EcuCore
from plant.scenario import Scenario
from plant.sim import run
from tools.evaluation.campaign import ecu_view, select, suite_runs

CAL = load_calibration(None)
CORNERS = ("fl", "fr", "rl", "rr")
FIELDS = ("state", "health_q15", "confidence_halfpct", "saturation_count", "vrel_rms_q6_mmps",
          "dtc_status", "amber_lamp")


def _streaming(body: np.ndarray, wheel: np.ndarray, ok: np.ndarray,
               cycles: tuple[int, ...], ride: np.ndarray | None = None,
               fresh: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The reference: EcuCore.step tick by tick, every CoreOutput field recorded."""
    core = EcuCore(CAL)
    rows: dict[str, list[object]] = {f: [] for f in FIELDS}
    bl, wl, okl = body.tolist(), wheel.tolist(), ok.tolist()
    n = len(bl)
    rl = (np.zeros((n, 4), dtype=int) if ride is None else ride).tolist()
    fl = (np.zeros((n, 4), dtype=bool) if fresh is None else fresh).tolist()
    for k in range(n):
        out = core.step(CoreInput(k, tuple(bl[k]), tuple(wl[k]), tuple(okl[k]), -1,  # type: ignore[arg-type]
                                  tuple(rl[k]), tuple(fl[k])))
        if k in cycles:
            core.start_operation_cycle()
        cs = out.corners
        rows["state"].append([c.state for c in cs])
        rows["health_q15"].append([c.health_q15 for c in cs])
        rows["confidence_halfpct"].append([c.confidence_halfpct for c in cs])
        rows["saturation_count"].append([c.saturation_count for c in cs])
        rows["vrel_rms_q6_mmps"].append([c.vrel_rms_q6_mmps for c in cs])
        rows["dtc_status"].append(list(out.dtc_status))
        rows["amber_lamp"].append(out.amber_lamp)
    return {f: np.array(v) for f, v in rows.items()}


def _assert_identical(batch: BatchOutput, ref: dict[str, np.ndarray]) -> None:
    for f in FIELDS:
        got = getattr(batch, f)
        assert got.shape == ref[f].shape, f
        bad = np.flatnonzero((got != ref[f]).reshape(len(got), -1).any(axis=1))
        assert bad.size == 0, f"{f} differs first at tick {bad[0] if bad.size else None}"


def _counts(result: object) -> tuple[np.ndarray, np.ndarray]:
    body = np.stack([result.body_raw[c] for c in CORNERS], axis=1)  # type: ignore[attr-defined]
    wheel = np.stack([result.wheel_raw[c] for c in CORNERS], axis=1)  # type: ignore[attr-defined]
    return body.astype(np.int16), wheel.astype(np.int16)


DRIVES = {
    "worn-ramp-C": Scenario(road_class="C", speed_profile="ramp:30:90:20", duration_s=90.0,
                            sensor="mems", health=(0.6, 1.0, 1.0, 0.7), seed=3),
    "heavy-front-C": Scenario(road_class="C", speed_kph=60.0, duration_s=80.0, sensor="mems",
                              health=(1.0, 0.9, 0.7, 1.0), load_kg=(700.0, 700.0, 480.0, 480.0),
                              seed=11),
    "rough-D-fast": Scenario(road_class="D", speed_kph=100.0, duration_s=60.0, sensor="mems",
                             health=(0.75, 0.7, 0.9, 1.0), seed=7),
    # 650 kg fronts on their stops: loads read in the stiffened band (WORN or no verdict)
    "stiffened-worn-C": Scenario(road_class="C", speed_kph=60.0, duration_s=150.0,
                                 sensor="mems", health=(0.5, 0.9, 1.0, 0.7),
                                 load_kg=(650.0, 650.0, 480.0, 480.0), seed=5),
    # near the stops 5-20 % of the time: WORN against worn_rough_q15, or ROAD_TOO_ROUGH
    "rough-band-D": Scenario(road_class="D", speed_kph=100.0, duration_s=150.0, sensor="mems",
                             health=(0.5, 0.95, 0.6, 1.0), seed=2),
}


def _standstill_start() -> tuple[np.ndarray, np.ndarray]:
    """The first 60 s of campaign run full-019 (stop-and-go from a standstill, class A, heavy
    front): noise-only solves at the start leave a gate load of up to 5318 kg, whole periods
    are dropped, and the gate's load relaxes (the n_new == 0 path of the solve)."""
    spec = dataclasses.replace(select(suite_runs("full"), ["full-019"])[0], duration_s=60.0)
    return _counts(ecu_view(spec, run(spec.scenario())))


@pytest.fixture(scope="module")
def drives() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    out = {name: _counts(run(sc)) for name, sc in DRIVES.items()}
    out["standstill-start-A"] = _standstill_start()
    return out


@pytest.mark.parametrize("name", [*DRIVES, "standstill-start-A"])
def test_batch_equals_streaming_on_simulated_drives(
        drives: dict[str, tuple[np.ndarray, np.ndarray]], name: str) -> None:
    body, wheel = drives[name]
    ok = np.ones(body.shape, dtype=bool)
    ref = _streaming(body, wheel, ok, (0,))
    (batch,) = run_batch(CAL, body[None], wheel[None])
    _assert_identical(batch, ref)
    assert (ref["state"][-1] > 0).all()  # past INIT: the comparison saw the estimator work
    if name == "worn-ramp-C":  # the DTC path moved: worn corners confirmed
        assert ref["dtc_status"][-1, 0] & CDTC and ref["dtc_status"][-1, 3] & CDTC
        assert (ref["state"] == WORN).any()
    if name == "stiffened-worn-C":  # the worn front is judged in the stiffened band
        assert (ref["state"][:, 0] == WORN).any() and (ref["state"][:, 1] == NO_VERDICT_LOAD).any()
    if name == "rough-band-D":  # worn corners judged in the rough band, healthy never
        assert (ref["state"][:, 2] == WORN).any() and not (ref["state"][:, 1::2] == WORN).any()
        assert (ref["state"][60 * 200:] != OK).all()
    if name == "heavy-front-C":
        assert (ref["state"][:, :2] == NO_VERDICT_LOAD).any() or (
            ref["state"][:, :2] == ROAD_TOO_ROUGH).any()


def test_batch_equals_streaming_with_ride_heights() -> None:
    """Ride heights as the node gives them, with a stretch where the RL sensor reads 35 mm
    extended (the left-right check drops that axle's ride load) and a gap of no fresh
    values: the ride-height path of the kernel (EMA, load, checks) equals the core's."""
    from tools.evaluation.ecurun import ride_inputs

    r = run(Scenario(road_class="B", speed_kph=80.0, duration_s=150.0, seed=3, model="full",
                     sensor="mems", health=(1.0, 0.7, 0.75, 0.9), friction_n=50.0))
    body, wheel = _counts(r)
    rides = ride_inputs(r, body.shape[0])
    assert rides is not None
    ride, fresh = rides[0].copy(), rides[1].copy()
    ride[90 * 200:110 * 200, 2] -= 700
    fresh[60 * 200:70 * 200, :2] = False
    ok = np.ones(body.shape, dtype=bool)
    ref = _streaming(body, wheel, ok, (0,), ride, fresh)
    batch = BatchEcu(CAL).run(body, wheel, None, (0,), ride_height_s12=ride, ride_fresh=fresh)
    _assert_identical(batch, ref)
    solved = BatchEcu(CAL, python_solve=True).run(body, wheel, None, (0,),
                                                  ride_height_s12=ride, ride_fresh=fresh)
    _assert_identical(solved, ref)
    plain = _streaming(body, wheel, ok, (0,))
    assert (ref["state"][-1, 2] == WORN) and (plain["state"][-1, 2] != WORN)


def test_batch_equals_streaming_with_faulty_ride_heights() -> None:
    """The ride-height monitor's paths: FL stuck, FR inverted (each fails its windows, the
    estimator forgets its ride mean, the DTC confirms), RL good until it sticks at 60 s
    (passed, then failed), RR good but without fresh values for 20 s."""
    from ecu.core.dtc import DtcKind, dtc_index
    from tools.evaluation.ecurun import ride_inputs

    r = run(Scenario(road_class="C", speed_kph=70.0, duration_s=100.0, seed=14, model="full",
                     sensor="mems", health=(0.9, 0.9, 0.9, 0.75), friction_n=100.0,
                     load_kg=(620.0, 620.0, 526.0, 526.0)))
    body, wheel = _counts(r)
    rides = ride_inputs(r, body.shape[0])
    assert rides is not None
    ride, fresh = rides[0].copy(), rides[1].copy()
    ride[:, 0] = 0
    ride[:, 1] = -ride[:, 1]
    ride[60 * 200:, 2] = ride[60 * 200, 2]
    fresh[30 * 200:50 * 200, 3] = False
    ok = np.ones(body.shape, dtype=bool)
    ref = _streaming(body, wheel, ok, (0,), ride, fresh)
    batch = BatchEcu(CAL).run(body, wheel, None, (0,), ride_height_s12=ride, ride_fresh=fresh)
    _assert_identical(batch, ref)
    final = ref["dtc_status"][-1]
    assert [bool(final[dtc_index(DtcKind.RIDE_HEIGHT, c)] & CDTC) for c in range(4)] == [
        True, True, True, False]


def test_many_runs_at_once_equal_one_at_a_time(
        drives: dict[str, tuple[np.ndarray, np.ndarray]]) -> None:
    body, wheel = drives["rough-D-fast"]
    n = 6000
    bs = np.stack([body[:n], body[n:2 * n], wheel[:n]])
    ws = np.stack([wheel[:n], wheel[n:2 * n], body[:n]])
    outs = run_batch(CAL, bs, ws)
    for r in range(3):
        ref = _streaming(bs[r], ws[r], np.ones((n, 4), dtype=bool), (0,))
        _assert_identical(outs[r], ref)


def test_batch_equals_streaming_on_pathological_inputs(
        drives: dict[str, tuple[np.ndarray, np.ndarray]]) -> None:
    body, wheel = (a.astype(np.int64) for a in drives["worn-ramp-C"])
    body = body[:16000].copy()
    wheel = wheel[:16000].copy()
    rng = np.random.default_rng(42)
    n = len(body)
    ok = np.ones((n, 4), dtype=bool)
    # a +-8 g wheel sensor clipped at its rails through the first two level windows
    # (NOT_COMPLETE there, where the window means alone would fail the level test)
    t = np.arange(4500) / 200.0
    wheel[:4500, 3] = np.clip(np.rint(2048 + 20000 * np.sin(2 * np.pi * 9.3 * t)), -16384,
                              16384)
    wheel[3000:3400, 0] = 32767  # full scale, both signs, body and wheel
    wheel[3400:3500, 0] = -32768
    body[5000:5300, 1] = -32768
    body[5300:5310, 1] = 32767
    wheel[7000:9000, 2] = 2100  # stuck channel
    body[9000:9600, 3] = 0  # stuck at an implausible level
    ok[4000:4030, 2] = False  # a gap, then random losses (E2E rate)
    ok[10000:12000, 1] = rng.random(2000) < 0.8
    ok[12500:12600, :] = False  # all corners lost
    body[ok == False] = rng.integers(-32768, 32768, size=int((~ok).sum()))  # noqa: E712
    noise = rng.integers(-32768, 32768, size=(400, 4))
    wheel[14000:14400] = noise  # full-range random counts
    body[14400:14800] = noise
    # every channel freezes, staggered: while others move a frozen one debounces towards
    # "stuck" (-100 -> +100); the last one (wheel RR) counts as stuck just as body FL's
    # counter is one short of failing, and from then on nobody moves, so nobody is judged
    # (boundary tick 15298)
    body[15000:15600, 0] = 2040
    for j, (arr, c) in enumerate(((wheel, 0), (body, 1), (wheel, 1), (body, 2), (wheel, 2),
                                  (body, 3))):
        arr[15010 + 10 * j:15600, c] = 2060
    wheel[15199:15600, 3] = 2000
    cycles = (0, 6000, 13000)
    ref = _streaming(body, wheel, ok, cycles)
    batch = BatchEcu(CAL).run(body.astype(np.int16), wheel.astype(np.int16), ok, cycles)
    _assert_identical(batch, ref)
    assert (ref["state"] == SENSOR_FAULT).any()  # the monitors and DTCs really moved
    assert ref["saturation_count"].max() > 0
    assert (ref["dtc_status"][:, 4:] & 0x01).any()


def test_bad_shapes_are_rejected() -> None:
    ecu = BatchEcu(CAL)
    with pytest.raises(ValueError, match="body_q4_11 must be a"):
        ecu.run(np.zeros((10, 3), np.int16), np.zeros((10, 4), np.int16))
    with pytest.raises(ValueError, match="sample_ok"):
        ecu.run(np.zeros((10, 4), np.int16), np.zeros((10, 4), np.int16),
                np.ones((9, 4), bool))
    with pytest.raises(ValueError, match="int16"):
        ecu.run(np.full((10, 4), 40000), np.zeros((10, 4), np.int16))


def test_evaluation_run_ecu_batch_equals_streaming() -> None:
    from tools.evaluation.ecurun import run_ecu

    result = run(Scenario(road_class="C", speed_profile="ramp:30:90:20", duration_s=40.0,
                          sensor="mems", health=(0.6, 1.0, 1.0, 0.7), seed=3))
    seen: list[tuple[int, object]] = []
    seen_b: list[tuple[int, object]] = []
    stream = run_ecu(result, on_status=lambda k, o: seen.append((k, o)))
    batch = run_ecu(result, batch=True, on_status=lambda k, o: seen_b.append((k, o)))
    for name in ("tick", "state", "health_q15", "confidence_halfpct", "damper_dtc_status",
                 "sensor_dtc_confirmed", "load_dtc_confirmed", "amber_lamp_final"):
        assert np.array_equal(getattr(stream, name), getattr(batch, name)), name
    assert seen == seen_b and len(seen) == 400


def test_python_solve_fallback_path_equals_streaming(
        drives: dict[str, tuple[np.ndarray, np.ndarray]]) -> None:
    # the path taken when a window-end value could leave int64: the streaming code itself
    body, wheel = drives["worn-ramp-C"]
    body, wheel = body[:5000], wheel[:5000]
    ecu = BatchEcu(CAL, python_solve=True)
    first = ecu.run(body[:2345], wheel[:2345], cycle_start_after=(0,))
    rest = ecu.run(body[2345:], wheel[2345:])  # blocks continue seamlessly
    ref = _streaming(body, wheel, np.ones(body.shape, dtype=bool), (0,))
    joined = BatchOutput(*(np.concatenate([getattr(first, f), getattr(rest, f)])
                           for f in FIELDS))
    _assert_identical(joined, ref)
    assert ecu.python_solves == 2 * 5000 // CAL.solve_period_ticks
