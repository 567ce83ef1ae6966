"""Where a campaign's valid-estimate error lives: in convergence or steady state, in the
car or in the corner, in a few runs or everywhere.

    python benchmarks/error_spread.py DIR/runs.jsonl [--settle-s 120] [--top 8]

Reads the runs a `shockbench eval --out DIR` campaign saved (its every-1-s series) and
looks at the same samples as the report's "valid_error_p95": every second in which the
ECU reports a health (state OK or WORN), |reported - true health|. Nothing is re-run, so
it takes seconds. It prints:

- the p95 over all valid samples, and by the seconds since the corner's first valid
  sample: whether the tail is the convergence or the estimate the corner settles at;
- the error each corner settles at (median of its valid samples after `--settle-s`, for
  corners with at least `MIN_SETTLED_SAMPLES` of them), and its spread across corners
  split by the law of total variance into the part common to a car's corners (the run's
  mean) and each corner's deviation from its run's mean;
- the least-squares slope of the settled error on the corner's true health, and within
  each axle whose corners differ in true health, how much of that difference the reported
  healths show;
- the p95 by vehicle model and by sensor range and road class;
- the runs holding the most samples above the overall p95, each with the p95 without it.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tools.evaluation.metrics import corner_rows  # noqa: E402

MIN_SETTLED_SAMPLES = 60
SINCE_FIRST_VALID_BINS_S = (0, 10, 30, 60, 120, 240)
MIN_AXLE_HEALTH_STEP = 0.2


@dataclass(frozen=True)
class Sample:
    """One valid 1 s sample of one corner."""

    run_id: str
    corner: str
    t_s: float
    since_first_valid_s: float
    error: float
    """Reported minus true health."""
    health_true: float


@dataclass(frozen=True)
class VarianceSplit:
    """Spread of the corners' settled errors (population variances, corner-weighted):
    total = between_runs + within_runs exactly."""

    corners: int
    runs: int
    total_std: float
    between_runs_std: float
    """Std of each corner's run mean: the error common to a car's corners."""
    within_runs_std: float
    """Std of each corner's deviation from its run's mean."""


def valid_samples(rows: Iterable[dict[str, Any]]) -> list[Sample]:
    """Every valid sample of `tools.evaluation.metrics.corner_rows` rows."""
    out = []
    for r in rows:
        first = None
        for t_s, _km, _state, h in r["series"]:
            if h is None:
                continue
            first = t_s if first is None else first
            out.append(Sample(r["run_id"], r["corner"], float(t_s), float(t_s - first),
                              float(h - r["health_true"]), float(r["health_true"])))
    return out


def p95(errors: Sequence[float]) -> float:
    """95th percentile of |error| (numpy's linear interpolation, as the report)."""
    return float(np.quantile(np.abs(np.asarray(errors, dtype=float)), 0.95))


def settled_errors(samples: Iterable[Sample], settle_s: float,
                   min_samples: int = MIN_SETTLED_SAMPLES) -> dict[tuple[str, str], float]:
    """Per (run, corner): the median error of its valid samples after settle_s."""
    by_corner: dict[tuple[str, str], list[float]] = defaultdict(list)
    for s in samples:
        if s.t_s > settle_s:
            by_corner[(s.run_id, s.corner)].append(s.error)
    return {k: float(np.median(v)) for k, v in by_corner.items() if len(v) >= min_samples}


def split_variance(settled: dict[tuple[str, str], float]) -> VarianceSplit:
    """Law of total variance over the corners, grouped by run."""
    if not settled:
        raise ValueError("no corner has enough settled samples")
    by_run: dict[str, list[float]] = defaultdict(list)
    for (run_id, _corner), e in settled.items():
        by_run[run_id].append(e)
    values = np.array([e for es in by_run.values() for e in es])
    run_means = np.array([np.mean(es) for es in by_run.values() for _ in es])
    mean = values.mean()
    return VarianceSplit(len(values), len(by_run), float(np.sqrt(np.mean((values - mean) ** 2))),
                         float(np.sqrt(np.mean((run_means - mean) ** 2))),
                         float(np.sqrt(np.mean((values - run_means) ** 2))))


def health_slope(settled: dict[tuple[str, str], float],
                 health: dict[tuple[str, str], float]) -> tuple[float, float]:
    """Least-squares (intercept, slope) of the settled error on the true health."""
    keys = sorted(settled)
    h = np.array([health[k] for k in keys])
    if np.ptp(h) == 0:
        raise ValueError("the corners' true healths are all equal: no slope")
    slope, intercept = np.polyfit(h, np.array([settled[k] for k in keys]), 1)
    return float(intercept), float(slope)


def axle_gains(settled: dict[tuple[str, str], float], health: dict[tuple[str, str], float],
               min_health_step: float = MIN_AXLE_HEALTH_STEP) -> list[float]:
    """Per axle whose two corners both settled with true healths at least min_health_step
    apart: d(reported)/d(true) health between them, 1 + (e_L - e_R) / (h_L - h_R). Below
    1, the axle's estimate pulls its two corners towards each other."""
    gains = []
    for (run_id, corner), e_left in sorted(settled.items()):
        if corner[1] != "L" or (run_id, corner[0] + "R") not in settled:
            continue
        right = (run_id, corner[0] + "R")
        step = health[(run_id, corner)] - health[right]
        if abs(step) >= min_health_step - 1e-9:
            gains.append(1.0 + (e_left - settled[right]) / step)
    return gains


def runs_above(samples: Sequence[Sample], top: int) -> list[tuple[str, int, float, float]]:
    """The runs with the most samples above the overall p95: (run, count, share of all
    samples above it, p95 of the samples of every other run)."""
    limit = p95([s.error for s in samples])
    above = [s for s in samples if abs(s.error) > limit]
    count: dict[str, int] = defaultdict(int)
    for s in above:
        count[s.run_id] += 1
    ranked = sorted(count.items(), key=lambda kv: (-kv[1], kv[0]))[:top]
    return [(run_id, n, n / len(above), p95([s.error for s in samples if s.run_id != run_id]))
            for run_id, n in ranked]


def _print_groups(title: str, groups: dict[Any, list[float]], limit: float) -> None:
    total = sum(int(np.sum(np.abs(v) > limit)) for v in groups.values())
    print(f"\n{title}: samples, p95, share of the samples above the overall p95")
    for g in sorted(groups):
        v = groups[g]
        print(f"  {g!s:<24} {len(v):7d}  {p95(v):.4f}  "
              f"{np.sum(np.abs(np.asarray(v)) > limit) / max(total, 1):.3f}")


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs_jsonl", type=Path, help="DIR/runs.jsonl of `shockbench eval`")
    ap.add_argument("--settle-s", type=float, default=120.0,
                    help="a corner's settled error: its samples after this time (default 120)")
    ap.add_argument("--top", type=int, default=8, help="runs listed (default 8)")
    args = ap.parse_args(argv)
    try:
        results = [json.loads(line) for line in args.runs_jsonl.read_text().splitlines()
                   if line.strip()]
    except (OSError, json.JSONDecodeError) as e:
        raise SystemExit(f"{args.runs_jsonl}: not a campaign's runs.jsonl ({e})") from e
    rows = corner_rows(results)
    samples = valid_samples(rows)
    if not samples:
        raise SystemExit(f"{args.runs_jsonl}: no valid (OK or WORN) sample in any run")
    errors = [s.error for s in samples]
    limit = p95(errors)
    print(f"{len(results)} runs, {len(rows)} corners, {len(samples)} valid 1 s samples: "
          f"p95 {limit:.4f}")

    edges = (*SINCE_FIRST_VALID_BINS_S, float("inf"))
    since: dict[Any, list[float]] = {}
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        since[f"{lo:>3}-{hi:g} s"] = [s.error for s in samples if lo <= s.since_first_valid_s < hi]
    _print_groups("By the seconds since the corner's first valid sample", since, limit)
    for t in SINCE_FIRST_VALID_BINS_S[1:]:
        rest = [s.error for s in samples if s.since_first_valid_s >= t]
        print(f"  without each corner's first {t:3d} s: p95 {p95(rest):.4f} ({len(rest)} samples)")

    settled = settled_errors(samples, args.settle_s)
    split = split_variance(settled)
    health = {(r["run_id"], r["corner"]): r["health_true"] for r in rows}
    intercept, slope = health_slope(settled, health)
    print(f"\nSettled error (median after {args.settle_s:g} s, corners with >= "
          f"{MIN_SETTLED_SAMPLES} samples): {split.corners} corners of {split.runs} runs, "
          f"std {split.total_std:.4f}")
    print(f"  common to a car's corners (run mean): std {split.between_runs_std:.4f}")
    print(f"  corner about its run's mean:           std {split.within_runs_std:.4f}")
    print(f"  on the true health: {intercept:+.4f} {slope:+.4f} h")
    gains = axle_gains(settled, health)
    if gains:
        q25, q50, q75 = np.quantile(gains, (0.25, 0.5, 0.75))
        print(f"  within an axle (corners >= {MIN_AXLE_HEALTH_STEP:g} apart in true health, "
              f"{len(gains)} axles): d reported / d true health p25 {q25:.3f} p50 {q50:.3f} "
              f"p75 {q75:.3f}")

    spec = {r["run_id"]: r["spec"] for r in results}
    by_model: dict[Any, list[float]] = defaultdict(list)
    by_range_class: dict[Any, list[float]] = defaultdict(list)
    for s in samples:
        sp = spec[s.run_id]
        by_model[sp["model"]].append(s.error)
        by_range_class[f"{sp['range_g']:g} g, class {sp['road_class']}"].append(s.error)
    _print_groups("By vehicle model", by_model, limit)
    _print_groups("By sensor range and road class", by_range_class, limit)

    print(f"\nRuns with the most samples above the overall p95 ({limit:.4f}): samples above, "
          "share, p95 without the run")
    for run_id, n, share, p95_without in runs_above(samples, args.top):
        sp = spec[run_id]
        print(f"  {run_id:<10} {n:5d}  {share:.3f}  {p95_without:.4f}   class {sp['road_class']}, "
              f"{sp['speed_profile']} km/h, {sp['model']}, {sp['range_g']:g} g, extra noise "
              f"{sp['extra_noise_counts']:g} counts")


if __name__ == "__main__":
    main()
