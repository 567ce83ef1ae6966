"""`shockbench calibrate --c-header`: the calibration as a C99 header, compiled by a C
compiler and read back against the JSON the ECU loads."""

from __future__ import annotations

import dataclasses
import json
import subprocess
from pathlib import Path

import pytest

from ecu.calibration_c import calibration_to_c_header
from ecu.calibration_io import DEFAULT_CALIBRATION_PATH, load_calibration
from tests.c_build import REPO, build_driver, needs_cc, run_driver
from tools.cmd_bench import SHOCKBENCH_CMD


def _compile_and_dump(header: str, names_lengths: dict[str, int | None], tmp: Path) -> dict:
    """Every field as the compiled header holds it: {name: int or list of ints}."""
    (tmp / "cal.h").write_text(header)
    lines = ['#include "cal.h"', "#include <stdio.h>", "int main(void) {",
             "    const shockbench_calibration_t *c = &SHOCKBENCH_CALIBRATION;"]
    for name, n in names_lengths.items():
        if n is None:
            lines.append(f'    printf("{name}=%ld\\n", (long)c->{name});')
        else:
            lines.append(f'    printf("{name}=");')
            lines.append(f"    for (int i = 0; i < {n}; i++) "
                         f'printf(i ? ",%ld" : "%ld", (long)c->{name}[i]);')
            lines.append('    printf("\\n");')
    lines += ["    return 0;", "}", ""]
    binary = build_driver("\n".join(lines), tmp, "dump")
    dumped: dict = {}
    for line in run_driver(binary, ""):
        name, _, text = line.partition("=")
        values = [int(x) for x in text.split(",")]
        dumped[name] = values if names_lengths[name] is not None else values[0]
    return dumped


@needs_cc
def test_the_compiled_header_holds_the_shipped_json(tmp_path: Path) -> None:
    shipped = {k: v for k, v in json.loads(DEFAULT_CALIBRATION_PATH.read_text()).items()
               if not k.startswith("_")}
    header = calibration_to_c_header(load_calibration())
    lengths = {k: (len(v) if isinstance(v, list) else None) for k, v in shipped.items()}
    assert _compile_and_dump(header, lengths, tmp_path) == shipped


@needs_cc
def test_int32_limits_compile_and_a_wider_value_is_refused(tmp_path: Path) -> None:
    cal = load_calibration()
    edge = dataclasses.replace(cal)
    object.__setattr__(edge, "ridge_q30", -(2**31))  # past the validation: the literal only
    object.__setattr__(edge, "warmup_ticks", 2**31 - 1)
    dumped = _compile_and_dump(calibration_to_c_header(edge),
                               {"ridge_q30": None, "warmup_ticks": None}, tmp_path)
    assert dumped == {"ridge_q30": -(2**31), "warmup_ticks": 2**31 - 1}
    wide = dataclasses.replace(cal)
    object.__setattr__(wide, "holdoff_ticks", 2**31)
    with pytest.raises(ValueError, match="holdoff_ticks"):
        calibration_to_c_header(wide)
    no_period = dataclasses.replace(cal)
    object.__setattr__(no_period, "vel_gear_ticks", 0)  # past the validation
    with pytest.raises(ValueError, match="vel_gear_ticks: a tick period must be 1"):
        calibration_to_c_header(no_period)


def test_a_calibration_without_a_gear_period_is_refused() -> None:
    with pytest.raises(ValueError, match="vel_gear_ticks must be 1..65535"):
        dataclasses.replace(load_calibration(), vel_gear_ticks=0)


def test_cli_writes_json_and_header_of_the_same_vehicle(tmp_path: Path) -> None:
    args = ["calibrate", "-o", str(tmp_path / "cal.json"), "--c-header",
            str(tmp_path / "cal.h"), "--set", "ks_n_per_m=30000,30000,26000,26000"]
    r = subprocess.run([*SHOCKBENCH_CMD, *args], cwd=REPO, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    header = (tmp_path / "cal.h").read_text()
    cal = json.loads((tmp_path / "cal.json").read_text())
    assert "--set ks_n_per_m=30000,30000,26000,26000" in header.splitlines()[0]
    assert f".ms_gain_q16 = {{{', '.join(str(v) for v in cal['ms_gain_q16'])}}}," in header
    assert cal["ms_gain_q16"] != json.loads(DEFAULT_CALIBRATION_PATH.read_text())["ms_gain_q16"]
