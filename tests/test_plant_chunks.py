"""iter_chunks continues the run seamlessly: chunks concatenate to the whole run."""

from __future__ import annotations

import numpy as np

from plant.batch import run_batch
from plant.scenario import CORNERS, Scenario
from plant.sim import concat, iter_chunks, run


def test_chunks_equal_whole_run_with_mems_sensors() -> None:
    sc = Scenario(road_class="C", speed_kph=70.0, duration_s=3.0, seed=9, sensor="mems",
                  health=(0.6, 1.0, 0.9, 1.0))
    whole = run(sc)
    parts = list(iter_chunks(sc, 0.37))
    assert len(parts) == 9 and parts[1].time_s[0] == 0.37
    joined = concat(parts)
    np.testing.assert_allclose(joined.time_s, whole.time_s, atol=1e-12)
    for c in CORNERS:
        np.testing.assert_array_equal(joined.body_raw[c], whole.body_raw[c])
        np.testing.assert_array_equal(joined.wheel_raw[c], whole.wheel_raw[c])
    # The top-mount solver's guesses carry over between chunks: every truth value is the
    # same to the bit, not only the quantised counts.
    assert joined.truth.keys() == whole.truth.keys()
    for name, values in whole.truth.items():
        np.testing.assert_array_equal(joined.truth[name], values, err_msg=name)


def test_batch_returns_the_same_results_in_order() -> None:
    scenarios = [Scenario(duration_s=1.0, seed=s, road_class="D") for s in (1, 2, 3)]
    batch = run_batch(scenarios, workers=2)
    for sc, res in zip(scenarios, batch, strict=True):
        ref = run(sc)
        np.testing.assert_array_equal(res.body_raw["rr"], ref.body_raw["rr"])
