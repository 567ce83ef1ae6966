"""benchmarks/what_if.py's `no-stop-damping` variant changes the jounce bumpers' contact
damping and nothing else: the scenario equals the run's own with that one field at 0, and
a bumper pressed 10 mm in at 0.1 m/s pushes 500 Ns/m x 0.1 m/s = 50 N less (docs/plant.md:
contact damping 500 Ns/m)."""

from __future__ import annotations

import dataclasses

import numpy as np

from plant import bumpstop
from tests.benchmark_module import load_benchmark
from tools.evaluation.campaign import suite_runs


def test_no_stop_damping_changes_only_the_bumpers_contact_damping() -> None:
    run = next(s for s in suite_runs("full") if s.load_front_kg and s.load_front_kg > 660)
    changed = load_benchmark("what_if").no_stop_damping(run)
    assert changed.run_id == run.run_id and changed.seed == run.seed
    drawn, plain = run.scenario(), changed.scenario()
    for axle in ("front", "rear"):
        stop = getattr(drawn, axle).bumpstop
        assert stop.contact_damping_ns_per_m == 500.0
        assert getattr(plain, axle).bumpstop == dataclasses.replace(
            stop, contact_damping_ns_per_m=0.0)
    assert dataclasses.replace(plain, front=drawn.front, rear=drawn.rear) == drawn

    pen_m = 0.010
    x_m = drawn.front.bumpstop.free_travel_m + pen_m
    f_drawn = bumpstop.bumpstop_force(x_m, 0.1, bumpstop.pack(drawn.front.bumpstop)
                                      .reshape(1, -1), 0, 0)[0]
    f_plain = bumpstop.bumpstop_force(x_m, 0.1, bumpstop.pack(plain.front.bumpstop)
                                      .reshape(1, -1), 0, 0)[0]
    assert np.isclose(f_drawn - f_plain, 500.0 * 0.1)
    assert np.isclose(f_plain, 60_000.0 * pen_m)  # the soft stage alone, past the 2 mm ramp
