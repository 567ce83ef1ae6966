"""ISO 8608 road profiles: PSD level and slope, determinism, track coherence, events."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.integrate
import scipy.signal

from plant.road import (
    ISO8608_GD_N0_M3,
    RoadTrack,
    generate_track,
    isotropic_coherence,
    spatial_psd,
    with_pothole,
    with_speed_bump,
)

DX_M = 0.05
LENGTH_M = 4000.0


def _fit_slope_and_level(n: np.ndarray, psd: np.ndarray) -> tuple[float, float]:
    """Least-squares line in log-log over 0.05..1 cycles/m: (slope, PSD at 0.1 cycles/m)."""
    band = (n >= 0.05) & (n <= 1.0)
    slope, intercept = np.polyfit(np.log10(n[band]), np.log10(psd[band]), 1)
    return float(slope), float(10 ** (intercept + slope * math.log10(0.1)))


def test_class_table_is_iso8608_geometric_means() -> None:
    # ISO 8608 Table: class A lower bound 0, upper 32e-6; each class 4x (12 dB) the previous.
    assert ISO8608_GD_N0_M3["A"] == pytest.approx(16e-6)
    classes = "ABCDEFGH"
    assert tuple(ISO8608_GD_N0_M3) == tuple(classes)
    for a, b in zip(classes, classes[1:], strict=False):
        assert ISO8608_GD_N0_M3[b] == pytest.approx(4.0 * ISO8608_GD_N0_M3[a])


@pytest.mark.parametrize("road_class", ["B", "D"])
def test_psd_slope_and_level_both_tracks(road_class: str) -> None:
    track = generate_track(road_class, LENGTH_M, seed=11, dx_m=DX_M)
    for z in (track.left_m, track.right_m):
        slope, level = _fit_slope_and_level(*spatial_psd(z, track.dx_m))
        assert slope == pytest.approx(-2.0, abs=0.3)
        assert 0.7 <= level / ISO8608_GD_N0_M3[road_class] <= 1.4


def test_variance_matches_band_integral() -> None:
    # Independent check: var = integral of Gd over the generated band [0.01, Nyquist).
    gd0 = ISO8608_GD_N0_M3["C"]
    n_lo, n_hi = 0.01, 0.5 / DX_M
    expected_var = gd0 * 0.1**2 * (1 / n_lo - 1 / n_hi)
    track = generate_track("C", 20000.0, seed=5, dx_m=DX_M)
    assert np.var(track.left_m) == pytest.approx(expected_var, rel=0.25)


def test_same_seed_same_profile_different_seed_different() -> None:
    a = generate_track("C", 500.0, seed=3)
    b = generate_track("C", 500.0, seed=3)
    c = generate_track("C", 500.0, seed=4)
    np.testing.assert_array_equal(a.left_m, b.left_m)
    np.testing.assert_array_equal(a.right_m, b.right_m)
    assert np.max(np.abs(a.left_m - c.left_m)) > 1e-3
    assert a.n_samples == round(500.0 / 0.02) + 1 and a.length_m == pytest.approx(500.0)


def test_isotropic_coherence_matches_2d_integral() -> None:
    # Second implementation: integrate an isotropic 2-D spectrum S(k) ~ k^-3 (which gives the
    # w = 2 track PSD) across the lateral wavenumber, with and without the lateral offset B.
    width_m = 1.55
    for n in (0.02, 0.1, 0.3):
        def s2(m: float, n: float = n) -> float:
            return (n * n + m * m) ** -1.5

        plain, _ = scipy.integrate.quad(s2, 0, np.inf)
        cross, _ = scipy.integrate.quad(s2, 0, np.inf, weight="cos", wvar=2 * np.pi * width_m)
        assert isotropic_coherence(n, width_m) == pytest.approx(cross / plain, rel=1e-4)
    assert isotropic_coherence(0.0, width_m) == 1.0


def test_left_right_coherence_follows_model() -> None:
    track = generate_track("C", 20000.0, seed=21, dx_m=DX_M)
    n, msc = scipy.signal.coherence(track.left_m, track.right_m, fs=1 / DX_M, nperseg=2048)
    expected = isotropic_coherence(n, 1.55) ** 2
    # ~390 Welch segments; compare averages over bands of a few bins (estimator scatter
    # about 0.02-0.03 across seeds, plus a small window-leakage bias).
    for lo, hi in ((0.03, 0.06), (0.06, 0.1), (0.1, 0.15), (0.15, 0.25), (0.25, 0.4)):
        band = (n >= lo) & (n < hi)
        assert np.mean(msc[band]) == pytest.approx(np.mean(expected[band]), abs=0.07)
    # Partially correlated: highly coherent at long wavelengths, nearly independent at short.
    assert np.mean(msc[(n > 0.02) & (n < 0.04)]) > 0.8
    assert np.mean(msc[(n > 1.0) & (n < 5.0)]) < 0.02


def test_zero_track_width_gives_identical_tracks() -> None:
    track = generate_track("B", 200.0, seed=1, track_width_m=0.0)
    np.testing.assert_allclose(track.left_m, track.right_m, atol=1e-12)


def test_elevation_interpolates_and_rejects_beyond_end() -> None:
    track = RoadTrack(dx_m=0.5, left_m=np.array([0.0, 1.0, 3.0]), right_m=np.zeros(3))
    np.testing.assert_allclose(track.elevation_m("left", np.array([0.25, 0.75, 1.0])),
                               [0.5, 2.0, 3.0])
    road = generate_track("C", 50.0, seed=9)
    x = np.random.default_rng(0).uniform(0.0, 50.0, 1000)
    np.testing.assert_allclose(road.elevation_m("right", x),
                               np.interp(x, road.x_m(), road.right_m), rtol=0, atol=1e-15)
    assert road.elevation_m("left", 50.0) == pytest.approx(road.left_m[-1], abs=1e-15)
    with pytest.raises(ValueError, match="beyond the end"):
        track.elevation_m("left", np.array([1.01]))
    with pytest.raises(ValueError, match="before the track start"):
        track.elevation_m("right", -0.1)
    with pytest.raises(ValueError, match="unknown road side"):
        track.elevation_m("middle", 0.0)
    with pytest.raises(ValueError):
        track.left_m[0] = 5.0  # frozen arrays


def test_pothole_depth_and_side() -> None:
    base = generate_track("A", 100.0, seed=2)
    holed = with_pothole(base, x_m=50.0, depth_m=0.06, length_m=0.6, side="left")
    diff = holed.left_m - base.left_m
    assert diff.min() == pytest.approx(-0.06, abs=1e-12)
    assert base.x_m()[np.argmin(diff)] == pytest.approx(50.0)
    # Smooth raised cosine: zero outside +-0.3 m, half depth at +-0.15 m.
    assert np.all(diff[np.abs(base.x_m() - 50.0) > 0.3 + 1e-9] == 0.0)
    assert holed.elevation_m("left", 50.15) - base.elevation_m("left", 50.15) == pytest.approx(
        -0.03, abs=1e-9)
    np.testing.assert_array_equal(holed.right_m, base.right_m)
    both = with_pothole(base, 50.0, 0.06, 0.6)
    assert (both.right_m - base.right_m).min() == pytest.approx(-0.06, abs=1e-12)


def test_speed_bump_height_on_both_tracks() -> None:
    base = generate_track("A", 100.0, seed=2)
    bumped = with_speed_bump(base, x_m=30.0, height_m=0.08, length_m=3.0)
    for side in ("left", "right"):
        rise = bumped.side_m(side) - base.side_m(side)
        assert rise.max() == pytest.approx(0.08, abs=1e-12)
        assert rise.min() == 0.0
        assert np.count_nonzero(rise) == pytest.approx(3.0 / 0.02, abs=2)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"road_class": "Z"}, "unknown ISO 8608 road class 'Z'"),
        ({"length_m": -5.0}, "length_m"),
        ({"dx_m": 0.5}, "too coarse"),
        ({"dx_m": 0.0}, "dx_m must be positive"),
        ({"track_width_m": -1.0}, "track_width_m"),
        ({"n_min_cpm": 0.0}, "band"),
    ],
)
def test_generate_rejects_bad_arguments(kwargs: dict[str, object], match: str) -> None:
    args: dict[str, object] = {"road_class": "C", "length_m": 100.0, "seed": 1}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        generate_track(**args)  # type: ignore[arg-type]


def test_events_reject_bad_arguments() -> None:
    base = generate_track("A", 20.0, seed=1)
    with pytest.raises(ValueError, match="depth_m must be positive"):
        with_pothole(base, 10.0, -0.05, 0.5)
    with pytest.raises(ValueError, match="length_m must be positive"):
        with_pothole(base, 10.0, 0.05, -0.5)
    with pytest.raises(ValueError, match="does not fit"):
        with_speed_bump(base, 19.5, 0.05, 3.0)
    with pytest.raises(ValueError, match="shorter than two road grid steps"):
        with_speed_bump(base, 10.0, 0.05, 0.01)
    with pytest.raises(ValueError, match="unknown pothole side"):
        with_pothole(base, 10.0, 0.05, 0.5, side="middle")
