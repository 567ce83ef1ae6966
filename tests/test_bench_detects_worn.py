"""The README's main command end to end: `shockbench bench --health FL=0.7` (bus, plant, ECU
and dashboard as separate OS processes) confirms the FL "service damper" DTC, lights the amber
lamp, and the dashboard shows both; the healthy corners get no service DTC."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

from tests.c_build import needs_cc
from tests.test_bus import clean_can_env, use_loopback_bus  # noqa: F401
from tools.cmd_bench import SHOCKBENCH_CMD
from tools.dashboard.dtc import dtc_text

REPO = Path(__file__).resolve().parents[1]
CONFIRMED_DTC = 0x08
WARNING_INDICATOR = 0x80


def _bench(run_dir: Path, *extra: str) -> dict:
    proc = subprocess.run(
        [*SHOCKBENCH_CMD, "bench", "--plain", "--json", "--road", "C", "--speed-kph", "80",
         "--duration-s", "120", "--health", "FL=0.7", "--speedup", "10",
         "--run-dir", str(run_dir), *extra],
        cwd=REPO, capture_output=True, text=True, timeout=240,
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)  # type: ignore[no-any-return]


def test_bench_confirms_worn_front_left(clean_can_env, monkeypatch, tmp_path) -> None:  # noqa: F811
    from ecu.core.dtc import DtcKind, dtc_code

    use_loopback_bus(monkeypatch)
    run_dir = tmp_path / "run"
    summary = _bench(run_dir)

    scenario = summary["scenario"]
    assert (scenario["road"], scenario["speed_kph"], scenario["speed_profile"]) == ("C", 80.0, None)
    assert summary["amber_lamp"] is True
    assert summary["corners"]["FL"]["service_damper"] is True
    assert summary["corners"]["FL"]["state"] == "WORN"
    assert 55.0 <= summary["corners"]["FL"]["health_pct"] <= 80.0  # true health 70 %
    for corner in ("FR", "RL", "RR"):
        assert summary["corners"][corner]["service_damper"] is False, corner
        assert summary["corners"][corner]["state"] != "WORN", corner
    fl_code = dtc_text(dtc_code(DtcKind.DAMPER, 0))
    failed = {d["dtc"]: d["status"] for d in summary["dtcs_failed"]}
    assert set(failed) == {fl_code}
    assert failed[fl_code] & CONFIRMED_DTC and failed[fl_code] & WARNING_INDICATOR
    # a UDS tester read the same from the ECU before it stopped (0x19 0x02, mask 0x09)
    assert {d["dtc"]: d["status"] for d in summary["uds"]["dtcs_failed"]} == failed
    # ... with the freeze frame of the first failure: the corner was WORN then (the damper
    # test fails only on a WORN window), after the 12 s warm-up, at the scenario's 80 km/h
    first = summary["uds"]["dtcs_failed"][0]["first_failed"]
    assert first["state"] == "WORN" and first["record"] == "first"
    assert 12.0 < first["time_in_cycle_s"] < 120.0
    assert abs(first["speed_kph"] - 80.0) < 0.5
    assert first["health"] < 0.85

    # the dashboard process saw the same: lamp on, FL DTC confirmed with the lamp request
    dash = (run_dir / "dash.log").read_text()
    assert "SERVICE DAMPER lamp ON" in dash
    fl_lines = [line for line in dash.splitlines() if f"DTC {fl_code}" in line]
    assert any("+confirmedDTC" in line and "+warningIndicatorRequested" in line
               for line in fl_lines), fl_lines
    assert "summary: FL WORN" in dash


@needs_cc
def test_the_c_firmware_on_the_bench_gives_the_python_result(clean_can_env, monkeypatch,  # noqa: F811
                                                              tmp_path) -> None:
    """`shockbench bench --ecu-firmware c`: the ECU process runs the C node, core and UDS
    server (ecu.c_node). Same drive as above: the same summary (corners, DTCs, the UDS
    tester's read-back with its freeze frame) and the same stored memory, word for word."""
    from ecu.dtc_store import load_snapshot

    use_loopback_bus(monkeypatch)
    python = _bench(tmp_path / "python")
    c = _bench(tmp_path / "c", "--ecu-firmware", "c")
    assert (python.pop("ecu_firmware"), c.pop("ecu_firmware")) == ("python", "c")
    python.pop("wall_s"), c.pop("wall_s")
    assert c == python
    assert c["corners"]["FL"]["service_damper"] and c["uds"]["dtcs_failed"]
    stored = [load_snapshot(tmp_path / run / "dtc.json").snapshot for run in ("python", "c")]
    assert stored[0] is not None and stored[1] == stored[0]
