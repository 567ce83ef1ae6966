"""Evaluation campaign: Monte Carlo runs of plant + ECU, metrics against the plant's truth,
the thesis's candidate indicators, and the report (see docs/results.md)."""
