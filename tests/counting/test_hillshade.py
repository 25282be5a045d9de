"""Shaded relief (counting.hillshade): analytic values, symmetries and validation."""

import numpy as np
import pytest

from counting.hillshade import hillshade, slope_components
from ctem.errors import UserError


@pytest.mark.parametrize("elevation_deg", [10.0, 30.0, 45.0, 90.0])
def test_flat_surface_is_sine_of_sun_elevation(elevation_deg):
    shade = hillshade(np.full((8, 8), 123.0), 2.0, elevation_deg=elevation_deg, azimuth_deg=17.0)
    np.testing.assert_allclose(shade, np.sin(np.deg2rad(elevation_deg)), rtol=0, atol=1e-15)


def test_zero_exaggeration_is_flat():
    rng = np.random.default_rng(3)
    shade = hillshade(rng.normal(size=(16, 16)), 1.0, vertical_exaggeration=0.0, elevation_deg=30.0)
    np.testing.assert_allclose(shade, 0.5, atol=1e-15)


def test_periodic_sinusoid_matches_the_analytic_lambert_formula():
    """z = A sin(k x): periodic central differences give p = A sin(k h)/h cos(k x) exactly."""
    n, h, a_m = 64, 5.0, 20.0
    k = 2 * np.pi / (n * h)
    x_m = np.arange(n) * h
    z = np.tile(a_m * np.sin(k * x_m), (n, 1))
    az, el = np.deg2rad(90.0), np.deg2rad(35.0)          # sun in the east
    ve = 1.5
    p = ve * a_m * np.sin(k * h) / h * np.cos(k * x_m)
    expected = (-p * np.sin(az) * np.cos(el) + np.sin(el)) / np.sqrt(1 + p**2)
    shade = hillshade(z, h, azimuth_deg=90.0, elevation_deg=35.0, vertical_exaggeration=ve)
    np.testing.assert_allclose(shade, np.tile(np.clip(expected, 0, 1), (n, 1)), atol=1e-13)
    # Slopes facing the eastern sun (dz/dx < 0) are brighter than those facing west.
    assert shade[0, n // 2] > shade[0, 0]


def test_slope_facing_the_sun_at_its_zenith_angle_is_fully_lit():
    """A plane tilted towards the sun by (90 - e) has its normal along the sun: I = 1."""
    el_deg = 60.0
    slope = np.tan(np.deg2rad(90.0 - el_deg))
    h = 1.0
    rows = np.arange(6, dtype=float)[:, None] * np.ones((1, 6))
    z = -rows * h * slope             # rises towards the north (row 0): faces south
    shade = hillshade(z, h, azimuth_deg=180.0, elevation_deg=el_deg, periodic=False)
    np.testing.assert_allclose(shade, 1.0, atol=1e-12)
    # From the north the same plane faces away from the sun: the cosine is clipped to 0.
    dark = hillshade(z, h, azimuth_deg=0.0, elevation_deg=20.0, periodic=False)
    np.testing.assert_allclose(dark, 0.0, atol=1e-12)


def test_north_is_up():
    z = -np.arange(8, dtype=float)[:, None] * np.ones((1, 8))  # rises towards row 0 (north)
    dz_dx, dz_dy_north = slope_components(z, 1.0, periodic=False)
    np.testing.assert_allclose(dz_dy_north, 1.0)
    np.testing.assert_allclose(dz_dx, 0.0)


def test_hillshade_commutes_with_periodic_shift_and_azimuth_is_periodic():
    rng = np.random.default_rng(11)
    z = rng.normal(size=(20, 24))
    shade = hillshade(z, 3.0, azimuth_deg=200.0, elevation_deg=25.0, vertical_exaggeration=2.0)
    shifted = hillshade(np.roll(z, (5, -7), axis=(0, 1)), 3.0, azimuth_deg=200.0,
                        elevation_deg=25.0, vertical_exaggeration=2.0)
    np.testing.assert_allclose(shifted, np.roll(shade, (5, -7), axis=(0, 1)), atol=1e-15)
    again = hillshade(z, 3.0, azimuth_deg=200.0 + 720.0, elevation_deg=25.0,
                      vertical_exaggeration=2.0)
    np.testing.assert_allclose(again, shade, atol=1e-12)
    assert shade.min() >= 0.0 and shade.max() <= 1.0


def test_exaggeration_equals_scaling_the_elevation():
    rng = np.random.default_rng(5)
    z = rng.normal(size=(10, 10))
    np.testing.assert_allclose(hillshade(z, 1.0, vertical_exaggeration=3.0),
                               hillshade(3.0 * z, 1.0), atol=1e-15)


@pytest.mark.parametrize("kwargs, match", [
    ({"elevation_deg": 0.0}, "elevation_deg: must be in"),
    ({"elevation_deg": 95.0}, "elevation_deg: must be in"),
    ({"vertical_exaggeration": -1.0}, "vertical_exaggeration: must be >= 0"),
    ({"azimuth_deg": float("nan")}, "azimuth_deg: must be a finite"),
])
def test_bad_parameters_raise_user_error(kwargs, match):
    with pytest.raises(UserError, match=match):
        hillshade(np.zeros((4, 4)), 1.0, **kwargs)
    with pytest.raises(UserError, match="pixel_size_m: must be > 0"):
        hillshade(np.zeros((4, 4)), 0.0)
    with pytest.raises(UserError, match="2-D grid"):
        hillshade(np.zeros(4), 1.0)


def test_the_fast_renderer_agrees_with_hillshade():
    from counting.hillshade import HillshadeRenderer, contrast_limits

    rng = np.random.default_rng(3)
    z = rng.normal(0.0, 2.0, size=(40, 50))
    r = HillshadeRenderer(z, 1.5, periodic=True)
    for az, el, ve in [(315.0, 45.0, 1.0), (90.0, 10.0, 3.0), (200.0, 70.0, 3.0), (0.0, 90.0, 0.0)]:
        fast = r.render(azimuth_deg=az, elevation_deg=el, vertical_exaggeration=ve)
        assert fast.dtype == np.float32
        ref = hillshade(z, 1.5, azimuth_deg=az, elevation_deg=el, vertical_exaggeration=ve)
        np.testing.assert_allclose(fast, ref, atol=3e-7)
    assert np.all(ref == 1.0)                              # sun overhead, no relief: flat
    ref = hillshade(z, 1.5, azimuth_deg=90.0, elevation_deg=10.0, vertical_exaggeration=3.0)
    lo, hi = contrast_limits(ref, 5.0)
    assert (lo, hi) == pytest.approx(tuple(np.percentile(ref, [5.0, 95.0])))
    assert contrast_limits(np.full((4, 4), 0.5), 1.0) == (0.0, 1.0)
