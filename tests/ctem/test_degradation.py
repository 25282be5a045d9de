"""Diffusion and slope collapse: twins, conservation, known limits, termination."""

import numpy as np
import pytest

from ctem import degradation
from ctem._kernels import collapse as collapse_kernel
from ctem._kernels import diffusion as diffusion_kernel
from ctem._kernels import stamp
from ctem.errors import UserError
from ctem.surface import Surface
from tests.reference import collapse as collapse_reference
from tests.reference import diffusion as diffusion_reference

PIX_M = 10.0
CENTRES = [(20.0, 20.0), (0.0, 13.3), (39.9, 7.2), (12.6, 0.07), (20.4, 39.7)]


def _spec(n, row_c, col_c, reach_px):
    spec = np.zeros(stamp.WIN_SIZE, np.int64)
    stamp.window_spec(spec, n, PIX_M, col_c * PIX_M, row_c * PIX_M, reach_px * PIX_M, 1)
    return spec


@pytest.mark.parametrize("row_c, col_c", CENTRES)
@pytest.mark.parametrize("reach_px", [6.0, 30.0])
def test_diffusion_matches_reference_and_conserves_volume(row_c, col_c, reach_px, rng):
    n = 40
    spec = _spec(n, row_c, col_c, reach_px)
    h, w = spec[stamp.WIN_HEIGHT], spec[stamp.WIN_WIDTH]
    kappa = np.zeros((h, w))
    kappa[1:-1, 1:-1] = rng.uniform(0, 2.5, size=(h - 2, w - 2))  # K = 0 on the border (the margin)
    if h == n:
        kappa[:] = rng.uniform(0, 2.5, size=(h, w))
    z1 = rng.normal(size=(n, n))
    z2 = z1.copy()
    v0 = z1.sum()
    steps = diffusion_kernel.diffuse_window(z1, spec, kappa, np.empty((2, h, w)))
    assert steps == diffusion_reference.diffuse_window(z2, spec, kappa, None) == int(np.ceil(4 * kappa.max()))
    np.testing.assert_allclose(z1, z2, atol=1e-12)
    assert z1.sum() == pytest.approx(v0, abs=1e-11)  # flux form: volume kept to rounding


def test_whole_grid_diffusion_conserves_volume_and_decays_a_mode_at_the_analytic_rate(rng):
    # z = cos(2 pi k x / L): the explicit scheme multiplies the mode by
    # (1 - 4 c sin^2(pi k / n))^m per sub-step (von Neumann), -> exp(-K t (2 pi k / L)^2)
    n, k = 64, 3
    x = np.arange(n)
    z0 = np.cos(2 * np.pi * k * x / n)[None, :] * np.ones((n, 1))
    s = Surface(z0.copy(), PIX_M)
    kappa_m2 = 50.0 * PIX_M**2
    m = degradation.diffuse_surface(s, kappa_m2)
    factor = (1 - 4 * (kappa_m2 / PIX_M**2 / m) * np.sin(np.pi * k / n) ** 2) ** m
    np.testing.assert_allclose(s.elevation_m, factor * z0, atol=1e-12)
    assert factor == pytest.approx(np.exp(-kappa_m2 * (2 * np.pi * k / (n * PIX_M)) ** 2), rel=0.02)
    rough = Surface(rng.normal(size=(n, n)), PIX_M)
    v0 = rough.volume_m3()
    degradation.diffuse_surface(rough, rng.uniform(0, 3 * PIX_M**2, size=(n, n)))
    assert rough.volume_m3() == pytest.approx(v0, abs=1e-9 * PIX_M**2 * n)
    with pytest.raises(UserError, match="diffusivity_m2"):
        degradation.diffuse_surface(rough, -1.0)


@pytest.mark.parametrize("row_c, col_c", CENTRES)
def test_collapse_matches_reference(row_c, col_c, rng):
    n = 40
    spec = _spec(n, row_c, col_c, 8.0)
    h, w = spec[stamp.WIN_HEIGHT], spec[stamp.WIN_WIDTH]
    z1 = rng.normal(scale=15.0, size=(n, n))
    e1 = np.abs(rng.normal(scale=3.0, size=(n, n)))
    z2, e2 = z1.copy(), e1.copy()
    i1 = collapse_kernel.collapse_window(z1, e1, spec, PIX_M, 0.7, 1e-6 * PIX_M, 100000, np.empty((3, h, w)))
    i2 = collapse_reference.collapse_window(z2, e2, spec, PIX_M, 0.7, 1e-6 * PIX_M, 100000, None)
    assert 0 < i1 < 100000 and abs(i1 - i2) <= 1
    np.testing.assert_allclose(z1, z2, atol=1e-7)
    np.testing.assert_allclose(e1, e2, atol=1e-7)


def test_collapse_conserves_volume_and_leaves_no_steep_slope(rng):
    n = 48
    s = Surface(rng.normal(scale=20.0, size=(n, n)), PIX_M)  # slopes up to ~8
    v0 = s.volume_m3()
    num_iter = degradation.collapse_slopes(s)
    assert num_iter < degradation.MAX_NUM_COLLAPSE_ITER
    assert s.volume_m3() == pytest.approx(v0, abs=1e-8 * n * n * PIX_M**2)
    assert degradation.max_slope(s) <= 0.7 + 2e-6
    # a surface already at repose is left alone
    assert degradation.collapse_slopes(s) == 0


def test_collapse_of_a_step_relaxes_to_the_angle_of_repose():
    # a 100 m cliff on a 10 m grid (slope 10) becomes a ramp whose steepest link is 0.7
    n = 64
    z = np.zeros((n, n))
    z[:, 16:48] = 100.0
    s = Surface(z, PIX_M)
    degradation.collapse_slopes(s, critical_tangent=0.7)
    assert s.volume_m3() == pytest.approx(100.0 * 32 * n * PIX_M**2, rel=1e-12)
    assert degradation.max_slope(s) == pytest.approx(0.7, abs=1e-3)
    # 1-D problem: rows stay identical
    np.testing.assert_allclose(s.elevation_m, np.broadcast_to(s.elevation_m[0], (n, n)), atol=1e-9)
    with pytest.raises(UserError, match="critical_tangent"):
        degradation.collapse_slopes(s, critical_tangent=0.0)
