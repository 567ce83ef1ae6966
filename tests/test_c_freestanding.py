"""The C core builds as firmware would build it: freestanding C99 (only <stdint.h>, no
libc), with the warnings firmware projects turn into errors (-Wconversion,
-Wsign-conversion, -Wshadow, -Wcast-align, -Wstrict-prototypes), for this machine and,
where the compiler can, for a 32-bit target (-m32); and its state fits the 512 B per corner
budget there, checked at compile time."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

from ecu.calibration_c import calibration_to_c_header
from ecu.calibration_io import load_calibration
from tests.c_build import CC, REPO, needs_cc

pytestmark = needs_cc

FIRMWARE = r"""
#include <stdint.h>
#include "shockbench_calibration.h"
#include "shockbench_core.h"

/* the per-corner state budget (issue target <= 512 B): estimator and ride-height monitor
   shared over four corners, plus a corner's accelerometer monitors */
typedef char sb_state_budget[((sizeof(sb_est_t) + sizeof(sb_ride_mon_t)) / 4
                              + sizeof(sb_corner_mon_t) <= @BUDGET@) ? 1 : -1];

static sb_core_t core;

int ecu_init(void) { return sb_core_init(&core, &SHOCKBENCH_CALIBRATION, 0); }

uint8_t ecu_tick(const int16_t body[4], const int16_t wheel[4], const uint8_t ok[4],
                 int32_t speed_q9_7, const int16_t ride_s12[4], const uint8_t fresh[4]) {
    sb_core_step(&core, body, wheel, ok, speed_q9_7, ride_s12, fresh);
    return core.amber_lamp;
}
"""
FLAGS = ["-std=c99", "-ffreestanding", "-Os", "-Wall", "-Wextra", "-Werror", "-pedantic",
         "-Wconversion", "-Wsign-conversion", "-Wshadow", "-Wcast-align",
         "-Wstrict-prototypes"]


def _compile(tmp_path: Path, extra: list[str], budget: int = 512) -> subprocess.CompletedProcess:
    assert CC is not None
    (tmp_path / "shockbench_calibration.h").write_text(calibration_to_c_header(load_calibration()))
    src = tmp_path / "firmware.c"
    src.write_text(FIRMWARE.replace("@BUDGET@", str(budget)))
    return subprocess.run([CC, *FLAGS, *extra, "-I", str(REPO / "c"), "-I", str(tmp_path), "-c",
                           str(src), "-o", str(tmp_path / "firmware.o")],
                          capture_output=True, text=True)


def test_the_core_builds_freestanding_with_firmware_warnings(tmp_path: Path) -> None:
    build = _compile(tmp_path, [])
    assert build.returncode == 0, build.stderr


def test_the_budget_check_can_fail(tmp_path: Path) -> None:
    build = _compile(tmp_path, [], budget=400)
    assert build.returncode != 0 and "sb_state_budget" in build.stderr


def test_the_core_builds_for_a_32_bit_target(tmp_path: Path) -> None:
    probe = _compile(tmp_path, ["-m32"])
    if probe.returncode != 0 and ("-m32" in probe.stderr or "unrecognized" in probe.stderr
                                  or "not supported" in probe.stderr):
        pytest.skip(f"this compiler has no 32-bit target: {probe.stderr.strip()[:200]}")
    assert probe.returncode == 0, probe.stderr


NODE_UNIT = r"""
#include <stdint.h>
#include "shockbench_calibration.h"
#include "shockbench.h"
#include "shockbench_e2e_ids.h"
#include "shockbench_node.h"
#include "shockbench_uds.h"

static sb_core_t core;
static sb_node_t node;
static sb_uds_t uds;
static const uint8_t version[] = {'1', '.', '0'};

void can_transmit(void *ctx, const sb_frame_t *frame);

int ecu_init(void) {
    int rc = sb_core_init(&core, &SHOCKBENCH_CALIBRATION, 0);
    sb_node_init(&node, &core, can_transmit, 0, 0);
    sb_uds_init(&uds, &node, version, (uint8_t)sizeof version);
    return rc;
}

int ecu_uds(const uint8_t *req, int len, int functional, uint32_t now_ms, uint8_t *resp,
            int cap) {
    return sb_uds_handle(&uds, req, len, functional, now_ms, resp, cap);
}

void ecu_on_frame(const sb_frame_t *frame) { sb_node_on_frame(&node, frame); }
void ecu_on_idle(void) { sb_node_on_idle(&node); }
void ecu_clear(int index) { sb_node_clear_dtcs(&node, index); }
void ecu_stop(void) { sb_node_finish(&node); }
"""


def _node_unit(tmp_path: Path, extra: list[str]) -> tuple[subprocess.CompletedProcess, Path]:
    """Compile the unit of core, node and UDS server (the header of `shockbench dbc
    --c-source` only: the generated .c uses memset from the C library)."""
    from dbc.c_source import write_c_sources

    assert CC is not None
    write_c_sources(tmp_path)
    (tmp_path / "shockbench_calibration.h").write_text(calibration_to_c_header(load_calibration()))
    src = tmp_path / "node_unit.c"
    src.write_text(NODE_UNIT)
    obj = tmp_path / "node_unit.o"
    return subprocess.run([CC, *FLAGS, *extra, "-I", str(REPO / "c"), "-I", str(tmp_path),
                           "-c", str(src), "-o", str(obj)], capture_output=True, text=True), obj


@pytest.mark.parametrize("target", [[], ["-m32"]], ids=["native", "m32"])
def test_the_node_builds_freestanding_with_firmware_warnings(tmp_path: Path,
                                                             target: list[str]) -> None:
    build, _ = _node_unit(tmp_path, target)
    if target and build.returncode != 0 and ("-m32" in build.stderr
                                             or "unrecognized" in build.stderr):
        pytest.skip(f"this compiler has no 32-bit target: {build.stderr.strip()[:200]}")
    assert build.returncode == 0, build.stderr


DIVIDE_HELPERS = re.compile(r"__(u?div|u?mod|aeabi_[iu]?l?div|aeabi_[iu]?divmod)")
X86_DIVIDE = re.compile(r"\s(i?div[bwlq]?|div[sp][sd]|vdiv\w+)\s")


@pytest.mark.parametrize("opts", [["-Os"], ["-O2"], ["-m32", "-Os"]],
                         ids=["Os", "O2", "m32-Os"])
def test_the_firmware_has_no_division(tmp_path: Path, opts: list[str]) -> None:
    """Core, node and UDS server compiled: no call of a division helper (libgcc's __udivdi3 and the
    like, which a 32-bit target needs for a 64-bit division) and, on x86, no division
    instruction."""
    build, obj = _node_unit(tmp_path, opts)
    if "-m32" in opts and build.returncode != 0 and ("-m32" in build.stderr
                                                     or "unrecognized" in build.stderr):
        pytest.skip(f"this compiler has no 32-bit target: {build.stderr.strip()[:200]}")
    assert build.returncode == 0, build.stderr
    nm, objdump = shutil.which("nm"), shutil.which("objdump")
    if nm is None or objdump is None:
        pytest.skip("no binutils (nm, objdump) here")
    undefined = subprocess.run([nm, "-u", str(obj)], capture_output=True, text=True).stdout
    assert not DIVIDE_HELPERS.search(undefined), undefined
    assert "can_transmit" in undefined  # the listing is real
    code = subprocess.run([objdump, "-d", str(obj)], capture_output=True, text=True).stdout
    arch = subprocess.run([objdump, "-f", str(obj)], capture_output=True, text=True).stdout
    if "i386" not in arch:  # i386, i386:x86-64
        pytest.skip("the instruction check knows x86 only")
    found = [line for line in code.splitlines() if X86_DIVIDE.search(line)]
    assert not found, found[:5]
