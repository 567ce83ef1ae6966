"""Faulty ride-height sensors on healthy cars, through the whole ECU: the ride-height
plausibility monitor (ecu.core.ride_monitor) sets the corner's ride-height DTC (C1A5x-64)
and keeps its values out of the estimator, so no fault gives a "service damper".

The cars are heavy healthy ones (every damper h = 0.9) whose spring term is stiffened by
friction or their stops, where a ride load read too light lowers the WORN reference: the
estimator fed the faulty values directly goes WORN (the check that these tests can fail)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from ecu.calibration_io import load_calibration
from ecu.core.dtc import CDTC, TF, DtcKind, dtc_index
from ecu.core.estimator import WORN, DamperEstimator
from ecu.core.pipeline import CoreInput, EcuCore
from ecu.core.ride_monitor import PASSED
from plant.scenario import Scenario
from plant.sim import SimResult, run
from tools.evaluation.ecurun import ride_inputs

CAL = load_calibration()
FS = 200
Fault = Callable[[np.ndarray], np.ndarray]
CARS = {
    # 640 kg fronts on class B: resting near their stops
    "heavy-B": Scenario(road_class="B", speed_kph=90.0, duration_s=150.0, seed=5, model="full",
                        sensor="mems", health=(0.9,) * 4, load_kg=(640.0, 640.0, 540.0, 540.0),
                        friction_n=50.0),
    # 620 kg fronts with 100 N of strut friction on class C
    "friction-C": Scenario(road_class="C", speed_kph=70.0, duration_s=150.0, seed=14,
                           model="full", sensor="mems", health=(0.9,) * 4,
                           load_kg=(620.0, 620.0, 526.0, 526.0), friction_n=100.0),
}
FAULTS: dict[str, Fault] = {
    "stuck at the design height": lambda x: np.zeros_like(x),
    "inverted": lambda x: -x,
    "stuck 15 mm extended": lambda x: np.full_like(x, -300),
}


@pytest.fixture(scope="module")
def drives() -> dict[str, SimResult]:
    return {name: run(sc) for name, sc in CARS.items()}


def _inputs(r: SimResult, fault: Fault, corners: tuple[int, ...]
            ) -> tuple[list[list[int]], list[list[int]], list[list[int]], list[list[bool]]]:
    body = np.stack([r.body_raw[c] for c in r.corners], 1)
    wheel = np.stack([r.wheel_raw[c] for c in r.corners], 1)
    rides = ride_inputs(r, len(body))
    assert rides is not None
    ride, fresh = rides[0].copy(), rides[1]
    for c in corners:
        ride[:, c] = np.clip(fault(ride[:, c]), -2047, 2046)
    return body.tolist(), wheel.tolist(), ride.tolist(), fresh.tolist()


def _ecu(r: SimResult, fault: Fault, corners: tuple[int, ...]
         ) -> tuple[np.ndarray, tuple[int, ...]]:
    """States after every 1 s and the final DTC status bytes of EcuCore."""
    body, wheel, ride, fresh = _inputs(r, fault, corners)
    core = EcuCore(CAL)
    core.start_operation_cycle()
    states = []
    out = None
    for k in range(len(body)):
        out = core.step(CoreInput(k, tuple(body[k]), tuple(wheel[k]), (True,) * 4, -1,  # type: ignore[arg-type]
                                  tuple(ride[k]), tuple(fresh[k])))  # type: ignore[arg-type]
        if (k + 1) % FS == 0:
            states.append([c.state for c in out.corners])
    assert out is not None
    return np.array(states), out.dtc_status


def _estimator_alone(r: SimResult, fault: Fault, corners: tuple[int, ...]) -> np.ndarray:
    """States after every 1 s of the estimator fed the faulty ride values directly."""
    body, wheel, ride, fresh = _inputs(r, fault, corners)
    est = DamperEstimator(CAL)
    states = []
    for k in range(len(body)):
        est.step(tuple(body[k]), tuple(wheel[k]), (True,) * 4, tuple(ride[k]), tuple(fresh[k]))
        if (k + 1) % FS == 0:
            states.append(list(est.state))
    return np.array(states)


@pytest.mark.parametrize("car, fault", [("heavy-B", "stuck at the design height"),
                                        ("friction-C", "inverted"),
                                        ("heavy-B", "stuck 15 mm extended")])
def test_an_axle_of_faulty_ride_sensors_sets_their_dtcs_and_no_service_damper(
        drives: dict[str, SimResult], car: str, fault: str) -> None:
    r = drives[car]
    front = (0, 1)
    assert (_estimator_alone(r, FAULTS[fault], front)[:, front] == WORN).any(), \
        "without the monitor this fault gives a false WORN"
    states, dtc = _ecu(r, FAULTS[fault], front)
    assert not (states == WORN).any()
    for c in range(4):
        assert not dtc[dtc_index(DtcKind.DAMPER, c)] & (TF | CDTC)
        ride_dtc = dtc[dtc_index(DtcKind.RIDE_HEIGHT, c)]
        assert bool(ride_dtc & CDTC) == (c in front), f"corner {c}: ride DTC {ride_dtc:#x}"


def test_sound_ride_sensors_pass_and_are_used(drives: dict[str, SimResult]) -> None:
    r = drives["heavy-B"]
    body, wheel, ride, fresh = _inputs(r, lambda x: x, ())
    core = EcuCore(CAL)
    core.start_operation_cycle()
    for k in range(len(body)):
        out = core.step(CoreInput(k, tuple(body[k]), tuple(wheel[k]), (True,) * 4, -1,  # type: ignore[arg-type]
                                  tuple(ride[k]), tuple(fresh[k])))  # type: ignore[arg-type]
    for c in range(4):
        assert out.dtc_status[dtc_index(DtcKind.RIDE_HEIGHT, c)] & (TF | CDTC) == 0
        assert core.ride_monitor.verdict_u8[c] == PASSED and core.estimator.ride_trusted[c]
        assert core.estimator.rh_n_u16[c] >= CAL.rh_min_samples  # its ride mean is in use


def test_a_corner_coded_alone_with_a_faulty_ride_sensor_gets_no_service_damper() -> None:
    """A one-corner rig (quarter car FL, `EcuCore(fitted=FL only)`) has no left-right check
    of its ride height. Its 640 kg corner's ride sensor reads inverted: the estimator fed it
    directly goes WORN; through the ECU the ride DTC confirms and the corner is never WORN."""
    r = run(Scenario(road_class="B", speed_kph=90.0, duration_s=150.0, seed=5, model="quarter",
                     corners=("fl",), sensor="mems", health=(0.9,) * 4,
                     load_kg=(640.0, 640.0, 540.0, 540.0), friction_n=50.0))
    fitted = (True, False, False, False)
    n = len(r.body_raw["fl"])
    rides = ride_inputs(r, n)
    assert rides is not None
    ride, fresh = rides[0].copy(), rides[1]
    ride[:, 0] = -ride[:, 0]
    body = [(int(b), 2048, 2048, 2048) for b in r.body_raw["fl"]]
    wheel = [(int(w), 2048, 2048, 2048) for w in r.wheel_raw["fl"]]
    rl, fl = ride.tolist(), fresh.tolist()
    core = EcuCore(CAL, fitted=fitted)
    core.start_operation_cycle()
    est = DamperEstimator(CAL, fitted)
    ecu_worn = est_worn = 0
    for k in range(n):
        out = core.step(CoreInput(k, body[k], wheel[k], fitted, -1, tuple(rl[k]),  # type: ignore[arg-type]
                                  tuple(fl[k])))  # type: ignore[arg-type]
        est.step(body[k], wheel[k], (True,) * 4, tuple(rl[k]), tuple(fl[k]))
        ecu_worn += out.corners[0].state == WORN
        est_worn += est.state[0] == WORN
    assert est_worn > 0, "without the monitor the inverted sensor gives a false WORN"
    assert ecu_worn == 0
    assert out.dtc_status[dtc_index(DtcKind.RIDE_HEIGHT, 0)] & CDTC
    assert not out.dtc_status[dtc_index(DtcKind.DAMPER, 0)] & (TF | CDTC)
