"""rich display of a DashboardModel: lamp, corner health bars, DTCs with status bits, bus stats."""

from __future__ import annotations

from rich.console import Group, RenderableType
from rich.panel import Panel
from rich.progress_bar import ProgressBar
from rich.table import Table
from rich.text import Text

from tools.dashboard.dtc import has_failed
from tools.dashboard.model import DashboardModel

_STATE_STYLES = {
    "OK": "green",
    "WORN": "bold dark_orange",
    "LEARNING": "cyan",
    "INIT": "dim",
    "SENSOR_FAULT": "bold red",
}
HEALTH_BAR_FULL_PCT = 120.0  # bar length: health above nominal stays visible
VERDICT_STATES = ("OK", "WORN")  # states whose health is a verdict; others show it dimmed


def lamp_panel(model: DashboardModel) -> Panel:
    """The amber SERVICE DAMPER tell-tale: lit, dark, or unknown before the first DTC_REPORT."""
    if model.amber_lamp:
        text = Text(" SERVICE DAMPER ", style="bold black on dark_orange")
        caption = "lamp ON"
    elif model.amber_lamp is None:
        text = Text(" SERVICE DAMPER ", style="dim")
        caption = "lamp ? (no DTC_REPORT yet)"
    else:
        text = Text(" SERVICE DAMPER ", style="grey30")
        caption = "lamp off"
    return Panel(Text.assemble(text, "  ", caption), title="Tell-tale", expand=False)


def corner_table(model: DashboardModel) -> Table:
    table = Table(title="Dampers", expand=False)
    table.add_column("Corner")
    table.add_column("State")
    table.add_column("Health", min_width=22)
    table.add_column("%", justify="right")
    table.add_column("Confidence", justify="right")
    table.add_column("v_rel rms", justify="right")
    table.add_column("Sat", justify="right")
    for corner, status in model.corners.items():
        if status is None:
            table.add_row(corner, Text("no data", style="dim"), "", "", "", "", "")
            continue
        verdict = status.state in VERDICT_STATES
        bar = ProgressBar(
            total=HEALTH_BAR_FULL_PCT,
            completed=min(status.health_pct, HEALTH_BAR_FULL_PCT),
            width=20,
            complete_style=("dark_orange" if status.state == "WORN" else "green") if verdict
            else "grey50",
        )
        pct = f"{status.health_pct:5.1f}"
        table.add_row(
            corner,
            Text(status.state, style=_STATE_STYLES.get(status.state, "yellow")),
            bar,
            pct if verdict else Text(f"({pct.strip()})", style="dim"),
            f"{status.confidence_pct:5.1f} %",
            f"{status.vrel_rms_mmps:7.1f} mm/s",
            str(status.saturation_count),
        )
    return table


def dtc_table(model: DashboardModel) -> Table:
    total = "?" if model.dtc_total is None else str(model.dtc_total)
    failed = [d for d in sorted(model.dtcs.values(), key=lambda d: d.index) if has_failed(d.status)]
    table = Table(
        title=f"DTCs: {len(failed)} failed ({len(model.dtcs)} seen of {total}; "
        "the others passed or not yet tested)",
        expand=False,
    )
    table.add_column("#", justify="right")
    table.add_column("DTC")
    table.add_column("Status", justify="right")
    table.add_column("ISO 14229-1 status bits")
    for dtc in failed:
        bits = ", ".join(dtc.status_bits) or "-"
        style = "bold dark_orange" if dtc.status & 0x80 else ""
        table.add_row(str(dtc.index), Text(dtc.text, style=style), f"0x{dtc.status:02X}", bits)
    return table


def stats_table(model: DashboardModel, now_s: float | None = None) -> Table:
    stats = model.stats(now_s)
    table = Table(title="Bus", expand=False, show_header=False)
    table.add_column("what")
    table.add_column("value", justify="right")
    table.add_row("frames/s", f"{stats.frames_per_s:.0f}")
    table.add_row(f"bus load @ {model.bitrate_bps // 1000} kbit/s", f"{stats.bus_load_pct:.1f} %")
    table.add_row("frames total", str(stats.frames_total))
    table.add_row("unknown frames", str(stats.unknown_frames))
    table.add_row("diagnostic (UDS) frames", str(stats.diagnostic_frames))
    if stats.e2e_errors:
        for name, count in sorted(stats.e2e_errors.items()):
            table.add_row(f"E2E errors {name}", Text(str(count), style="red"))
    else:
        table.add_row("E2E errors", "0")
    if model.bus_lost is not None:
        table.add_row("bus", Text(f"LOST: {model.bus_lost}", style="bold red"))
    return table


def render(model: DashboardModel, now_s: float | None = None) -> RenderableType:
    """The whole dashboard; `now_s` (the model's clock) ages the bus-statistics window."""
    return Group(
        lamp_panel(model),
        corner_table(model),
        dtc_table(model),
        stats_table(model, now_s),
    )
