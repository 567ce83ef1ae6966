"""The rich display, captured with a recording Console."""

from __future__ import annotations

import io

from rich.console import Console

from tools.dashboard.model import DamperStatus, DashboardModel, DtcReport
from tools.dashboard.render import render


def _text(model: DashboardModel, width: int = 120) -> str:
    console = Console(record=True, width=width, color_system=None, file=io.StringIO())
    console.print(render(model, now_s=0.5))
    return console.export_text()


def test_render_lamp_corners_and_dtcs() -> None:
    model = DashboardModel()
    model.feed(0.0, DamperStatus("FL", "OK", 0.98, 90.0, 0, 35.5))
    model.feed(0.1, DamperStatus("RR", "WORN", 0.6, 95.0, 2, 41.0))
    model.feed(0.2, DtcReport(True, 3, 0x5A0064, 0xAF, 8), 135)
    model.feed(0.3, DtcReport(True, 1, 0x5A0192, 0x00, 8), 135)  # passed: counted, not listed
    model.feed(0.4, DtcReport(True, 2, 0x5A0292, 0x50, 8), 135)  # not yet tested: same
    text = _text(model)
    assert "SERVICE DAMPER" in text and "lamp ON" in text
    lines = text.splitlines()
    row = {
        c: next(line for line in lines if line.strip("│┃ ").startswith(c))
        for c in ("FL", "FR", "RL", "RR")
    }
    assert "OK" in row["FL"] and "98.0" in row["FL"] and "90.0 %" in row["FL"]
    assert "WORN" in row["RR"] and "60.0" in row["RR"] and "95.0 %" in row["RR"]
    assert "no data" in row["FR"] and "no data" in row["RL"]
    dtc_row = next(line for line in lines if "C1A00-64" in line)
    assert "0xAF" in dtc_row and "warningIndicatorRequested" in text and "confirmedDTC" in text
    assert "DTCs: 1 failed (3 seen of 8;" in text
    assert "C1A01-92" not in text and "C1A02-92" not in text
    assert "frames/s" in text and "bus load @ 500 kbit/s" in text


def test_render_lamp_off_and_unknown() -> None:
    model = DashboardModel()
    assert "lamp ? (no DTC_REPORT yet)" in _text(model)
    model.feed(0.0, DtcReport(False, 0, 0x5A0064, 0x50, 1))
    text = _text(model)
    assert "lamp off" in text and "lamp ON" not in text


def test_health_without_a_verdict_is_shown_in_parentheses() -> None:
    # a heavy corner on its bumpstop: the estimate is not a verdict, so it must not read
    # like one (a worn-looking 45 % next to NO_VERDICT_LOAD)
    model = DashboardModel()
    model.feed(0.0, DamperStatus("FL", "NO_VERDICT_LOAD", 0.45, 80.0, 0, 30.0))
    model.feed(0.1, DamperStatus("FR", "WORN", 0.45, 80.0, 0, 30.0))
    lines = _text(model).splitlines()
    fl = next(line for line in lines if line.strip("│┃ ").startswith("FL"))
    fr = next(line for line in lines if line.strip("│┃ ").startswith("FR"))
    assert "(45.0)" in fl
    assert "45.0" in fr and "(45.0)" not in fr
