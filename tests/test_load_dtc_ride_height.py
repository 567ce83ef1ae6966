"""The LOAD DTC (C1A4x, load outside the calibrated range) on a car whose load is inside it.

Campaign run full-066: 530 kg fronts, 552 kg rears (inside the calibrated range), 109 N of
strut friction on class A. The friction stiffens every spring term, so the load estimate
reads light and FL and RR spend minutes in NO_VERDICT_LOAD. That is the estimate, not the
car: with ride-height sensors the ECU sees the load inside the range and stores no LOAD DTC;
with the accelerometers only it cannot tell the two apart, and stores one per corner. The
streaming core and the batch form agree.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ecu.calibration_io import load_calibration
from ecu.core.estimator import NO_VERDICT_LOAD
from plant.batch import run_batch
from tools.evaluation.campaign import ecu_view, select, suite_runs
from tools.evaluation.ecurun import default_core, run_ecu

CAL = load_calibration()


@pytest.mark.timeout(300)
def test_a_stiffened_estimate_with_the_ride_load_in_range_stores_no_load_dtc() -> None:
    spec = select(suite_runs("full"), ["full-066"])[0]
    assert (spec.load_front_kg, spec.road_class, spec.friction_n) == (530.0, "A", 109.0)
    loads = [spec.load_front_kg] * 2 + [spec.load_rear_kg] * 2
    assert all(lo <= m <= hi for lo, m, hi in zip(CAL.ms_min_kg, loads, CAL.ms_max_kg, strict=True))
    view = ecu_view(spec, run_batch([spec.scenario()], workers=1)[0])
    assert view.ride_raw, "the campaign's cars have ride-height sensors"

    stream = run_ecu(view, core=default_core())
    batch = run_ecu(view, core=default_core(), batch=True)
    assert np.array_equal(stream.load_dtc_confirmed, batch.load_dtc_confirmed)
    assert np.array_equal(stream.state, batch.state)
    dt_s = float(stream.time_s[1] - stream.time_s[0])
    nvl_s = (stream.state == NO_VERDICT_LOAD).sum(axis=0) * dt_s
    assert (nvl_s[[0, 3]] > 200).all(), nvl_s  # FL and RR: minutes without a load verdict
    assert not stream.load_dtc_confirmed.any()

    blind = dataclasses.replace(view, ride_raw={})
    accel_only = run_ecu(blind, core=default_core(), batch=True)
    assert accel_only.load_dtc_confirmed.all()
