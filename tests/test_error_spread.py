"""benchmarks/error_spread.py against error patterns built so that the answer is known:
run offsets of +-0.03 with corner deviations of +-0.01 about them split into stds of
exactly 0.03 and 0.01; errors of 0.04 - 0.05 h give that line; one run far off holds every
sample above the p95."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.benchmark_module import load_benchmark

es = load_benchmark("error_spread")


def _row(run_id: str, corner: str, h_true: float, error: float, duration_s: int = 300,
         invalid_first_s: int = 0) -> dict:
    """A corner row as tools.evaluation.metrics.corner_rows gives it: a series of
    [t_s, km, state, reported health or None] every second."""
    series = [[float(t), 0.0, 1 if t < invalid_first_s else 2,
               None if t < invalid_first_s else h_true + error] for t in range(duration_s)]
    return {"run_id": run_id, "corner": corner, "health_true": h_true, "series": series}


def test_seconds_since_first_valid_count_from_the_corners_own_first_estimate() -> None:
    s = es.valid_samples([_row("r0", "FL", 1.0, 0.02, duration_s=100, invalid_first_s=30)])
    assert len(s) == 70
    assert (s[0].t_s, s[0].since_first_valid_s) == (30.0, 0.0)
    assert (s[-1].t_s, s[-1].since_first_valid_s) == (99.0, 69.0)
    assert s[0].error == pytest.approx(0.02)


def test_run_offsets_and_corner_deviations_split_exactly() -> None:
    rows = []
    for i in range(4):
        run_offset = 0.03 if i % 2 == 0 else -0.03
        for corner, dev in zip(("FL", "FR", "RL", "RR"), (0.01, -0.01, 0.01, -0.01),
                               strict=True):
            rows.append(_row(f"r{i}", corner, 0.8, run_offset + dev))
    settled = es.settled_errors(es.valid_samples(rows), settle_s=120)
    assert len(settled) == 16
    split = es.split_variance(settled)
    assert (split.corners, split.runs) == (16, 4)
    assert split.between_runs_std == pytest.approx(0.03)
    assert split.within_runs_std == pytest.approx(0.01)
    assert split.total_std == pytest.approx((0.03 ** 2 + 0.01 ** 2) ** 0.5)


def test_corners_with_too_few_settled_samples_are_left_out() -> None:
    rows = [_row("r0", "FL", 1.0, 0.0, duration_s=120 + es.MIN_SETTLED_SAMPLES),
            _row("r0", "FR", 1.0, 0.0, duration_s=120 + es.MIN_SETTLED_SAMPLES + 1)]
    assert list(es.settled_errors(es.valid_samples(rows), settle_s=120)) == [("r0", "FR")]
    with pytest.raises(ValueError, match="settled"):
        es.split_variance({})


def test_health_slope_recovers_the_line_the_errors_were_built_on() -> None:
    rows = [_row(f"r{i}", "FL", h, 0.04 - 0.05 * h)
            for i, h in enumerate((0.5, 0.6, 0.7, 0.75, 0.9, 1.0))]
    settled = es.settled_errors(es.valid_samples(rows), settle_s=120)
    health = {(r["run_id"], r["corner"]): r["health_true"] for r in rows}
    intercept, slope = es.health_slope(settled, health)
    assert intercept == pytest.approx(0.04)
    assert slope == pytest.approx(-0.05)


def test_axle_gain_is_the_share_of_the_axles_health_step_the_estimates_show() -> None:
    # within each axle the reported health moves 0.9 of the true step: e = -0.1 (h - 0.75)
    rows = []
    for i, (h_left, h_right) in enumerate(((1.0, 0.7), (0.5, 0.9), (0.6, 0.8), (0.9, 0.8))):
        for corner, h in (("FL", h_left), ("FR", h_right), ("RL", 1.0), ("RR", 0.95)):
            rows.append(_row(f"r{i}", corner, h, -0.1 * (h - 0.75) + 0.02 * i))
    settled = es.settled_errors(es.valid_samples(rows), settle_s=120)
    health = {(r["run_id"], r["corner"]): r["health_true"] for r in rows}
    gains = es.axle_gains(settled, health)  # 0.1 apart (r3 front) and the rears: left out
    assert gains == pytest.approx([0.9, 0.9, 0.9], abs=1e-9)


def test_one_run_far_off_holds_every_sample_above_the_p95() -> None:
    rows = [_row(f"r{i:02d}", "FL", 1.0, 0.01, duration_s=100) for i in range(19)]
    rows.append(_row("bad", "FL", 1.0, -0.2, duration_s=100))
    samples = es.valid_samples(rows)
    # 2000 samples, 100 of them at |0.2|: numpy's linear quantile at 0.95 lies 0.05 of
    # the way from the 1900th sorted value (0.01) to the 1901st (0.2)
    assert es.p95([s.error for s in samples]) == pytest.approx(0.01 + 0.05 * 0.19)
    [(run_id, n, share, rest)] = es.runs_above(samples, top=3)
    assert (run_id, n, share) == ("bad", 100, 1.0)
    assert rest == pytest.approx(0.01)


def test_a_file_that_is_not_a_runs_jsonl_is_refused_by_name(tmp_path: Path) -> None:
    bad = tmp_path / "runs.jsonl"
    bad.write_text('{"run_id": "full-000"\n')
    with pytest.raises(SystemExit, match="runs.jsonl"):
        es.main([str(bad)])
