"""Step halving: the results do not depend on the integration step."""

from __future__ import annotations

import numpy as np
import pytest

from plant.scenario import CORNERS, Scenario
from plant.sim import run


def rel_rms(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean((b - b.mean()) ** 2)))


@pytest.mark.parametrize("model", ["full", "quarter"])
def test_halving_dt_changes_outputs_by_less_than_one_percent(model: str) -> None:
    # A rough road so the bumpstop, friction and top mount all take part.
    base = Scenario(road_class="D", speed_kph=60.0, duration_s=6.0, seed=5, model=model,
                    friction_n=100.0, health=(0.5, 1.0, 1.0, 0.8))
    coarse = run(base)
    fine = run(base.with_(dt_s=base.dt_s / 2))
    assert np.max(coarse.truth["bumpstop_force_fl_n"]) > 0  # the bumpstop was hit
    for c in CORNERS if model == "full" else base.corners:
        for name in (f"body_accel_{c}_mps2", f"wheel_accel_{c}_mps2", f"zs_{c}_m",
                     f"damper_force_{c}_n"):
            assert rel_rms(coarse.truth[name], fine.truth[name]) < 0.01, name
        for raw in (coarse.body_raw[c] - fine.body_raw[c], coarse.wheel_raw[c] - fine.wheel_raw[c]):
            assert np.sqrt(np.mean(raw.astype(float) ** 2)) < 0.01 * np.std(fine.wheel_raw[c])
