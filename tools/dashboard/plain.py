"""One text line per dashboard event, and the final summary, for logs and tests."""

from __future__ import annotations

from typing import Any

from tools.dashboard.dtc import has_failed
from tools.dashboard.model import Event


def format_event(event: Event, t0_s: float) -> str:
    """`[   12.345] kind text`, time in seconds since `t0_s` (the dashboard's start)."""
    return f"[{event.t_s - t0_s:9.3f}] {event.kind:<8} {event.text}"


def format_summary(summary: dict[str, Any]) -> list[str]:
    """The summary dict of `DashboardModel.summary()` as a few readable lines."""
    lamp = {True: "ON", False: "off", None: "?"}[summary["amber_lamp"]]
    lines = [
        f"summary: {summary['duration_s']:.1f} s, {summary['frames_total']} frames "
        f"({summary['frames_per_s']:.0f}/s), bus load {summary['bus_load_pct']:.1f} % "
        f"(peak {summary['bus_load_peak_pct']:.1f} %), unknown {summary['unknown_frames']}, "
        f"diagnostic {summary.get('diagnostic_frames', 0)}, "
        f"E2E errors {sum(summary['e2e_errors'].values())}",
        f"summary: SERVICE DAMPER lamp {lamp}",
    ]
    for corner, status in summary["corners"].items():
        if status is None:
            lines.append(f"summary: {corner} no data")
        else:
            lines.append(
                f"summary: {corner} {status['state']} health {status['health_pct']:.1f}% "
                f"confidence {status['confidence_pct']:.1f}%"
            )
    failed = [dtc for dtc in summary["dtcs"] if has_failed(dtc["status"])]
    lines.append(
        f"summary: {len(failed)} DTCs failed of {len(summary['dtcs'])} seen "
        "(the others passed or not yet tested)"
    )
    for dtc in failed:
        bits = ", ".join(dtc["status_bits"]) or "-"
        lines.append(f"summary: DTC {dtc['code']} status 0x{dtc['status']:02X} [{bits}]")
    for name, count in summary["e2e_errors"].items():
        lines.append(f"summary: E2E errors {name} {count}")
    if summary["bus_lost"] is not None:
        lines.append(f"summary: bus lost: {summary['bus_lost']}")
    return lines
