"""Static equilibrium, loads, bumpstop position, and the energy balance of a drop test."""

from __future__ import annotations

import numpy as np
import pytest

from dbc import ACCEL_LSB_MPS2
from plant import bumpstop
from plant.params import BumpstopParams, TopMountParams
from plant.scenario import Scenario
from plant.sim import Simulator, run

G = 9.80665
MS, MUS, KS, KT = 566.0, 54.0, 28_000.0, 160_000.0


def quarter(**kw) -> Scenario:
    base = dict(road_class="flat", duration_s=1.0, model="quarter", corners=("fl",),
                sensor="ideal")
    base.update(kw)
    return Scenario(**base)


def test_static_spring_force_and_deflection() -> None:
    r = run(quarter())
    # The spring carries the sprung weight, i.e. it is deflected Ms g / Ks from free length.
    np.testing.assert_allclose(r.truth["spring_force_fl_n"], MS * G, rtol=1e-9)
    assert r.truth["spring_force_fl_n"][0] / KS == pytest.approx(MS * G / KS)
    assert MS * G / KS == pytest.approx(0.1983, abs=1e-4)  # about 198 mm
    np.testing.assert_allclose(r.truth["tyre_force_fl_n"], (MS + MUS) * G, rtol=1e-9)
    np.testing.assert_array_equal(r.body_raw["fl"], round(G / ACCEL_LSB_MPS2))


def test_heavier_load_sits_lower_by_spring_and_tyre_compliance() -> None:
    light = Simulator(quarter())
    heavy = Simulator(quarter(load_kg={"fl": 640.0}))
    dm = 640.0 - MS
    (zs0,), (zu0,) = light.ref_zs, light.ref_zu
    (zs1,), (zu1,) = heavy.ref_zs, heavy.ref_zu
    assert zu1 - zu0 == pytest.approx(-dm * G / KT, rel=1e-6)
    assert zs1 - zs0 == pytest.approx(-dm * G * (1 / KS + 1 / KT), rel=1e-6)
    r = run(quarter(load_kg={"fl": 640.0}))
    np.testing.assert_allclose(r.truth["spring_force_fl_n"], 640.0 * G, rtol=1e-9)
    assert np.all(r.truth["bumpstop_force_fl_n"] == 0.0)


def test_load_into_bumpstop_is_carried_by_spring_plus_bumpstop() -> None:
    # 27 mm of free travel is used up by 77 kg more on a 28 N/mm spring.
    r = run(quarter(load_kg={"fl": 900.0}))
    spring = r.truth["spring_force_fl_n"][0]
    bump = r.truth["bumpstop_force_fl_n"][0]
    assert bump > 0.0
    assert spring + bump == pytest.approx(900.0 * G, rel=1e-7)


def test_bumpstop_curve_regions() -> None:
    p = BumpstopParams()
    x = np.array([0.0, 0.026, 0.027, 0.050, 0.069, 0.090, -0.079, -0.090])
    f = bumpstop.static_force_n(x, p)
    assert f[0] == f[1] == f[2] == 0.0  # free travel
    assert f[3] == pytest.approx(p.soft_n_per_m * (0.050 - 0.027))  # soft, past transition
    assert f[4] == pytest.approx(p.soft_n_per_m * (0.069 - 0.027))
    assert f[5] == pytest.approx(p.soft_n_per_m * 0.063 + p.hard_n_per_m * 0.020)
    assert f[6] == 0.0 and f[7] == pytest.approx(-p.rebound_n_per_m * 0.010)
    # Smooth: no jump where the contact starts (the ramp's slope stays below 2x the rate).
    xs = np.linspace(0.026, 0.032, 601)
    fs = bumpstop.static_force_n(xs, p)
    assert np.all(np.diff(fs) >= 0.0)
    assert np.max(np.diff(fs)) < 2.0 * p.soft_n_per_m * (xs[1] - xs[0])


@pytest.mark.parametrize("friction_n,topmount", [(0.0, False), (80.0, True)])
def test_drop_test_energy_balance(friction_n: float, topmount: bool) -> None:
    """Energy dissipated = loss of potential + kinetic + spring energy, within 1 %."""
    sc = quarter(duration_s=4.0, damper_linear_ns_per_m=1500.0, bumpstop=False,
                 friction_n=friction_n, topmount=topmount, initial_body_offset_m=0.05)
    r = run(sc)
    t = r.truth
    zs, zu, vs, vu = t["zs_fl_m"], t["zu_fl_m"], t["vs_fl_mps"], t["vu_fl_mps"]
    zn = t["node_fl_m"]
    ktm = TopMountParams().k_n_per_m if topmount else 0.0
    # Potentials about the design static position (spring and tyre preloaded).
    e_mech = (0.5 * MS * vs**2 + 0.5 * MUS * vu**2 + MS * G * zs + MUS * G * zu
              - MS * G * (zs - zu) + 0.5 * KS * (zs - zu) ** 2
              + (MS + MUS) * G * (-zu) + 0.5 * KT * zu**2
              + 0.5 * ktm * (zs - zn) ** 2)
    assert np.all(t["tyre_force_fl_n"] > 0)  # wheel stays on the road
    lost = e_mech[0] - e_mech
    dissipated = t["energy_dissipated_fl_j"]
    assert dissipated[-1] > 0.9 * (0.5 * KS * 0.05**2)  # most of the drop energy is gone
    np.testing.assert_allclose(lost, dissipated, atol=0.01 * dissipated[-1])
