"""The C core as an ECU form (`ecu.c_core.CEcu`, `shockbench eval --ecu c`): every output of
every tick equal to the numba batch form's, in blocks and with operation cycles, lost
samples and ride heights; the same campaign metrics; and clear errors where it cannot run."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ecu.batch import BatchEcu
from ecu.c_core import CCoreError, CEcu, build_library
from ecu.calibration_io import load_calibration
from ecu.core.pipeline import EcuCore
from plant.scenario import Scenario
from tests.c_build import needs_cc
from tests.test_c_estimator import plant_inputs
from tools.cli import main

pytestmark = needs_cc

CAL = load_calibration()
RUN = "quick-002"  # class C: estimates and verdicts, not only ROAD_TOO_ROUGH
FIELDS = ("state", "health_q15", "confidence_halfpct", "saturation_count", "vrel_rms_q6_mmps",
          "dtc_status", "amber_lamp")


@pytest.fixture(autouse=True)
def _cache(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path_factory.getbasetemp() / "cache"))


def test_every_output_of_every_tick_equals_the_numba_form() -> None:
    sc = Scenario(road_class="C", speed_kph=80.0, duration_s=120.0, seed=4, model="full",
                  sensor="mems", health=(0.6, 1.0, 0.9, 1.0), friction_n=40.0)
    x = plant_inputs(sc)
    n = x.shape[0]
    ok = np.ones((n, 4), bool)
    ok[6000:6300, 1] = False  # FR frames lost for 1.5 s
    ok[::97, 2] = False
    body, wheel, ride, fresh = x[:, 0:4], x[:, 4:8], x[:, 12:16], x[:, 16:20].astype(bool)
    c_ecu = CEcu(CAL)
    numba = BatchEcu(CAL)
    for lo, hi, cycles in ((0, 7000, (0, 4000)), (7000, n, (100,))):  # two blocks
        a = c_ecu.run(body[lo:hi], wheel[lo:hi], ok[lo:hi], cycles, ride[lo:hi], fresh[lo:hi])
        b = numba.run(body[lo:hi], wheel[lo:hi], ok[lo:hi], cycles, ride[lo:hi], fresh[lo:hi])
        for f in FIELDS:
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    assert a.state[-1, 0] == 3 and a.amber_lamp[-1]  # the worn FL is confirmed


def test_from_core_refuses_a_core_it_cannot_copy() -> None:
    stepped = EcuCore(CAL)
    stepped.start_operation_cycle()
    stepped.clear_dtcs()
    stepped.estimator.ticks = 1
    with pytest.raises(ValueError, match="fresh EcuCore"):
        CEcu.from_core(stepped)
    with pytest.raises(ValueError, match="fresh EcuCore"):
        CEcu.from_core(EcuCore(CAL, fitted=(True, True, False, False)))
    assert isinstance(CEcu.from_core(EcuCore(CAL)), CEcu)


def test_bad_inputs_are_named() -> None:
    ecu = CEcu(CAL)
    z = np.zeros((10, 4), np.int64)
    with pytest.raises(ValueError, match="body_q4_11 must hold int16 counts"):
        ecu.run(z + 40000, z)
    with pytest.raises(ValueError, match="wheel_q4_11 has 9 ticks"):
        ecu.run(z, z[:9])
    with pytest.raises(ValueError, match="ride_height_s12 must hold 12-bit signed values"):
        ecu.run(z, z, None, (), z + 3000, np.ones((10, 4), bool))


def test_no_compiler_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CC", "/nonexistent/cc")
    with pytest.raises(CCoreError, match="the C compiler /nonexistent/cc could not be run"):
        build_library(CAL)
    monkeypatch.setenv("CC", "false")  # a compiler that fails
    with pytest.raises(CCoreError, match="building the C core with false failed"):
        build_library(CAL)


def test_eval_with_the_c_core_gives_the_numba_forms_metrics(tmp_path: Path) -> None:
    outs = {}
    for form in ("numba", "c"):
        out = tmp_path / form
        assert main(["eval", "--suite", "quick", "--only", RUN, "--out", str(out),
                     "--no-progress", "--ecu", form]) == 0
        outs[form] = [json.loads(line) for line in (out / "runs.jsonl").open()]
    a, b = outs["numba"][0], outs["c"][0]
    assert (a["ecu_form"], b["ecu_form"]) == ("numba", "c")
    assert a["ecu_sha256"] != b["ecu_sha256"]  # the C form digests the headers it compiles
    assert a["metrics"] == b["metrics"]
    report = (tmp_path / "c" / "report.md").read_text()
    assert "the C core (c/shockbench_core.h" in report


def test_eval_and_replay_name_a_missing_compiler(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("CC", str(tmp_path / "no-cc"))
    assert main(["eval", "--suite", "quick", "--only", RUN, "--out", str(tmp_path / "o"),
                 "--no-progress", "--ecu", "c"]) == 2
    assert "--ecu c: the C compiler" in capsys.readouterr().err
    log = tmp_path / "empty.log"
    log.write_text("(0.000000) vcan0 100#0000000000000000\n")
    assert main(["replay", str(log), "--engine", "c"]) == 2
    assert "--engine c cannot replay this log: the C compiler" in capsys.readouterr().err


def test_an_unwritable_cache_is_a_clear_error(tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))
    with pytest.raises(CCoreError, match="cannot create the C core's cache"):
        build_library(CAL)
