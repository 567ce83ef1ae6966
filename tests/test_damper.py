"""Damper curves against the thesis tables; friction; the top-mount series solve."""

from __future__ import annotations

import numpy as np
import pytest

from plant import damper
from plant.topmount import solve_damper_velocity

V = (0.05, 0.1, 0.3, 0.6, 1.0, 1.2, 1.5)
# Thesis Tables 3.2-3.4, typed in again here (independent of plant.params).
TABLES = {
    "nominal": ((421, 735, 1303, 1649, 2127, 2362, 2744),
                (284, 343, 461, 627, 862, 1000, 1196)),
    "degraded20": ((336, 588, 1024, 1319, 1701, 1889, 2195),
                   (227, 274, 368, 501, 689, 800, 956)),
    "degraded30": ((294, 514, 912, 1154, 1488, 1653, 1920),
                   (198, 240, 322, 438, 603, 700, 837)),
}


@pytest.mark.parametrize("name", sorted(TABLES))
def test_force_equals_table_at_every_point(name: str) -> None:
    rebound, compression = TABLES[name]
    np.testing.assert_allclose(damper.force_n(np.array(V), name), rebound, rtol=0, atol=1e-9)
    np.testing.assert_allclose(damper.force_n(-np.array(V), name), -np.array(compression),
                               rtol=0, atol=1e-9)
    assert damper.force_n(0.0, name)[0] == 0.0


def test_piecewise_linear_between_points_and_extrapolated_beyond() -> None:
    rebound, compression = TABLES["nominal"]
    # Midway between 0.3 and 0.6 m/s: the mean of the two table forces.
    assert damper.force_n(0.45)[0] == pytest.approx(0.5 * (1303 + 1649))
    # Through the origin: 0.025 m/s is half of the 0.05 m/s force.
    assert damper.force_n(0.025)[0] == pytest.approx(421 / 2)
    assert damper.force_n(-0.025)[0] == pytest.approx(-284 / 2)
    # Beyond 1.5 m/s the last segment (1.2 -> 1.5) continues.
    slope_r = (2744 - 2362) / 0.3
    slope_c = (1196 - 1000) / 0.3
    assert damper.force_n(2.0)[0] == pytest.approx(2744 + 0.5 * slope_r)
    assert damper.force_n(-2.5)[0] == pytest.approx(-(1196 + 1.0 * slope_c))


def test_rebound_is_about_twice_compression_as_the_thesis_says() -> None:
    v = np.array(V)
    ratio = damper.force_n(v) / -damper.force_n(-v)
    assert 1.4 < np.median(ratio) < 2.6


def test_health_scales_nominal_and_approximates_degraded_tables() -> None:
    v = np.concatenate([-np.array(V), np.array(V), [0.2, -0.8, 1.7]])
    nominal = damper.force_n(v, "nominal")
    np.testing.assert_allclose(damper.force_n(v, "nominal", 0.8), 0.8 * nominal, rtol=1e-12)
    # h = 0.8 is close to Table 3.3 but not equal to it; h = 0.7 vs Table 3.4 likewise.
    for h, name in ((0.8, "degraded20"), (0.7, "degraded30")):
        rebound, compression = TABLES[name]
        table = np.concatenate([-np.array(compression)[::-1], np.array(rebound)])
        vv = np.concatenate([-np.array(V)[::-1], np.array(V)])
        scaled = damper.force_n(vv, "nominal", h)
        rel = np.abs(scaled - table) / table.__abs__()
        assert np.max(rel) < 0.05
        assert np.max(rel) > 1e-3


@pytest.mark.parametrize("h", [0.1, 1.3, float("nan")])
def test_health_outside_range_is_rejected(h: float) -> None:
    with pytest.raises(ValueError, match="health"):
        damper.curve_arrays("nominal", h)


def test_linear_damper_option() -> None:
    vel, force = damper.linear_curve_arrays(1500.0)
    v2, f2 = vel.reshape(1, -1), force.reshape(1, -1)
    for v in (-3.0, -0.2, 0.0, 0.01, 0.7, 2.0):
        assert damper.damper_force_slope(v, v2, f2, 0, 3)[0] == pytest.approx(1500.0 * v)


@pytest.mark.parametrize("table", ["nominal", "degraded30"])
def test_precomputed_slopes_give_the_same_force_to_the_bit(table: str) -> None:
    """The kernel's curve (slopes tabulated once, search from the last segment) equals the
    on-the-fly slope computation exactly, from any starting segment (at a breakpoint
    itself either adjacent segment may be taken: the same force to rounding)."""
    vel, force = damper.curve_arrays(table, 0.7)
    v2, f2 = vel.reshape(1, -1), force.reshape(1, -1)
    slope = damper.curve_slopes(v2, f2)
    assert slope.shape == (1, damper.N_POINTS - 1)
    rng = np.random.default_rng(3)
    for v in np.concatenate([rng.normal(0.0, 0.8, 200), vel, [-4.0, 4.0]]):
        ref = damper.damper_force_slope(float(v), v2, f2, 0, damper.N_POINTS // 2)
        for start in (0, 5, damper.N_POINTS - 2):
            got = damper.damper_force_pre(float(v), v2, f2, slope, 0, start)
            if v in vel:  # either segment: the same force to rounding
                assert got[0] == pytest.approx(ref[0], rel=1e-12, abs=1e-9)
            else:
                assert got[0] == ref[0] and got[1] == ref[1]


def test_friction_is_smoothed_coulomb() -> None:
    f, slope = damper.friction_force_slope(1.0, 100.0, 0.005)
    assert f == pytest.approx(100.0, rel=1e-4)
    f0, slope0 = damper.friction_force_slope(0.0, 100.0, 0.005)
    assert f0 == 0.0 and slope0 == pytest.approx(100.0 / 0.005)
    fn, _ = damper.friction_force_slope(-0.3, 100.0, 0.005)
    assert fn == pytest.approx(-100.0, rel=1e-3)


@pytest.mark.parametrize("friction_n", [0.0, 40.0, 150.0])
def test_topmount_solve_balances_node_forces(friction_n: float) -> None:
    """The node velocity satisfies F_d(u) + F_f(u) = k dz + c (v_rel - u), checked directly."""
    vel, force = damper.curve_arrays("nominal", 0.6)
    v2, f2 = vel.reshape(1, -1), force.reshape(1, -1)
    c, v0 = 3000.0, 0.005
    rng = np.random.default_rng(7)
    for _ in range(300):
        k_zrel = rng.normal(0, 3000.0)
        v_rel = rng.normal(0, 0.5)
        guess = rng.normal(0, 1.0)
        u = solve_damper_velocity(k_zrel, v_rel, c, v2, f2, 0, friction_n, v0, guess)
        fd = damper.force_n(u, "nominal", 0.6)[0]
        ff = friction_n * u / np.sqrt(u * u + v0 * v0)
        assert fd + ff == pytest.approx(k_zrel + c * (v_rel - u), abs=1e-5)
