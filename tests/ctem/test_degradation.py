"""Diffusion and slope collapse: twins, conservation, known limits, termination."""

import numpy as np
import pytest

from ctem import degradation
from ctem._kernels import collapse as collapse_kernel
from ctem._kernels import stamp
from ctem.errors import UserError
from ctem.surface import Surface
from tests.ctem._paths import PIX_M, assert_diffusion_matches_twin, window
from tests.reference import collapse as collapse_reference

CENTRES = [(20.0, 20.0), (0.0, 13.3), (39.9, 7.2), (12.6, 0.07), (20.4, 39.7)]


@pytest.mark.parametrize("row_c, col_c", CENTRES)
@pytest.mark.parametrize("reach_px", [6.0, 30.0])
def test_diffusion_matches_reference_and_conserves_volume(row_c, col_c, reach_px, rng):
    n = 40
    spec = window(n, row_c, col_c, reach_px)
    h, w = spec[stamp.WIN_HEIGHT], spec[stamp.WIN_WIDTH]
    kappa = np.zeros((h, w))
    kappa[1:-1, 1:-1] = rng.uniform(0, 2.5, size=(h - 2, w - 2))  # K = 0 on the border (the margin)
    if h == n:
        kappa[:] = rng.uniform(0, 2.5, size=(h, w))
    assert_diffusion_matches_twin(n, spec, kappa, rng, volume_atol=1e-11)  # flux form: volume kept to rounding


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
    spec = window(n, row_c, col_c, 8.0)
    h, w = spec[stamp.WIN_HEIGHT], spec[stamp.WIN_WIDTH]
    z1 = rng.normal(scale=15.0, size=(n, n))
    e1 = np.abs(rng.normal(scale=3.0, size=(n, n)))
    z2, e2 = z1.copy(), e1.copy()
    i1 = collapse_kernel.collapse_window(z1, e1, spec, PIX_M, 0.7, 1e-6 * PIX_M, 100000, np.empty((3, h, w)))
    i2 = collapse_reference.collapse_window(z2, e2, spec, PIX_M, 0.7, 1e-6 * PIX_M, 100000, None)
    assert i1 == i2 > 0
    assert np.array_equal(z1, z2) and np.array_equal(e1, e2)


def _jacobi_collapse(z, critical_tangent, tolerance):
    """The former scheme (before issue 4), on a 1 px, non-periodic window: every pass moves
    1/16 of each too-steep link's excess, all computed from the same heights."""
    z = z.copy()
    h, w = z.shape
    links = [((slice(0, h), slice(0, w - 1)), (slice(0, h), slice(1, w)), 1.0),
             ((slice(0, h - 1), slice(0, w)), (slice(1, h), slice(0, w)), 1.0),
             ((slice(0, h - 1), slice(0, w - 1)), (slice(1, h), slice(1, w)), np.sqrt(2.0)),
             ((slice(0, h - 1), slice(1, w)), (slice(1, h), slice(0, w - 1)), np.sqrt(2.0))]
    for _ in range(100000):
        dz = np.zeros_like(z)
        moved = False
        for a, b, length in links:
            diff = z[b] - z[a]
            excess = np.abs(diff) - critical_tangent * length
            q = np.where(excess > tolerance, excess / 16.0, 0.0) * np.sign(diff)
            moved |= bool(q.any())
            dz[a] += q
            dz[b] -= q
        if not moved:
            return z
        z += dz
    raise AssertionError("Jacobi collapse did not converge")


def _bowl_px(diameter_px, centre_px, size, depth_per_diameter):
    """A fresh bowl on a 1 px grid: paraboloid of depth ``depth_per_diameter * D`` inside the
    rim (wall slope ``2d/R = 4 depth_per_diameter``), rim height 0.04 D falling off as
    r^-3 outside (slope 0.24 at the rim)."""
    radius = diameter_px / 2
    r = np.hypot(*(np.indices((size, size)) + 0.5 - np.asarray(centre_px)[:, None, None]))
    rim = 0.04 * diameter_px
    inside = rim + depth_per_diameter * diameter_px * ((r / radius) ** 2 - 1)
    return np.where(r < radius, inside, rim * (radius / np.maximum(r, 1e-9)) ** 3)


def _collapse_px(z, tolerance=1e-6):
    z = z.copy()
    spec = np.zeros(stamp.WIN_SIZE, np.int64)
    spec[stamp.WIN_N] = z.shape[0] + 1  # a closed window holding the grid but one row and column
    spec[stamp.WIN_HEIGHT] = spec[stamp.WIN_WIDTH] = z.shape[0]
    big = np.zeros((z.shape[0] + 1,) * 2)
    big[:-1, :-1] = z
    num_iter = collapse_kernel.collapse_window(big, np.zeros_like(big), spec, 1.0, 0.7, tolerance, 100000,
                                               np.empty((3,) + z.shape))
    return big[:-1, :-1], num_iter


# Bounds from the scheme, not from its output. Fresh bowls of the crater form (d/D = 0.19,
# wall slope 0.76, excess 0.06) reach the Jacobi scheme's stable state: both stop when no link
# keeps more than the tolerance of excess, and a pixel's 8 links may each leave half of that on
# it, so the two end states (and the mirror images of a centred one) agree to 4 tolerances.
# On walls steeper than any fresh crater (d/D = 0.25: slope 1.0, excess 0.3) the stable state
# is not unique and the order of the colours leaves a trace; it must stay below a tenth of what
# the collapse itself changes (measured 2-4 %), as for rough ground below.
COLLAPSE_TOLERANCE_PX = 1e-6
BOWLS = [(32.0, 0.19), (64.0, 0.19), (32.0, 0.25), (64.0, 0.25)]


@pytest.mark.parametrize("diameter_px, depth", BOWLS)
def test_collapse_of_a_fresh_bowl_matches_the_former_jacobi_scheme_and_keeps_its_symmetry(
        diameter_px, depth):
    size = int(diameter_px) * 2 + 3
    z0 = _bowl_px(diameter_px, (size / 2 + 0.3, size / 2 - 0.2), size, depth)  # fractional centre
    z, num_iter = _collapse_px(z0, COLLAPSE_TOLERANCE_PX)
    assert 0 < num_iter < 400
    assert z.sum() == pytest.approx(z0.sum(), abs=1e-9 * size * size)
    assert collapse_reference_max_slope(z) <= 0.7 + 2 * COLLAPSE_TOLERANCE_PX
    jacobi = _jacobi_collapse(z0, 0.7, COLLAPSE_TOLERANCE_PX)
    change_px = np.abs(z0 - jacobi).max()
    assert change_px > 0.01
    bound_px = 4 * COLLAPSE_TOLERANCE_PX if depth == 0.19 else 0.1 * change_px
    assert np.abs(z - jacobi).max() < bound_px
    # centred on a pixel centre the bowl is symmetric under x -> -x, y -> -y, x <-> y: the
    # collapsed one must stay so (no preferred direction)
    zs, _ = _collapse_px(_bowl_px(diameter_px, (size / 2, size / 2), size, depth), COLLAPSE_TOLERANCE_PX)
    for image in (zs[::-1, :], zs[:, ::-1], zs.T):
        assert np.abs(zs - image).max() < bound_px


def collapse_reference_max_slope(z):
    """Steepest of the 8-neighbour slopes of a non-periodic 1 px grid."""
    return max(np.abs(np.diff(z, axis=1)).max(), np.abs(np.diff(z, axis=0)).max(),
               np.abs(z[1:, 1:] - z[:-1, :-1]).max() / np.sqrt(2.0),
               np.abs(z[1:, :-1] - z[:-1, 1:]).max() / np.sqrt(2.0))


def test_collapse_of_rough_ground_prefers_no_direction():
    # white noise of 0.5 px on a 1 px grid (a third of the links above repose): after
    # collapse, the mean slopes along x and y (and along the two diagonals) agree to 1 %
    # (measured -0.8 % and -0.05 %; 4.6 % and 0.9 % with full relaxation from the first pass
    # in the fixed order E, S, SE, SW), and the end state is near the former scheme's (rms
    # 0.008 px, 3.5 % of the rms change)
    z0 = np.random.default_rng(3).normal(scale=0.5, size=(96, 96))
    z, num_iter = _collapse_px(z0)
    assert z.sum() == pytest.approx(z0.sum(), abs=1e-9 * z.size)
    assert collapse_reference_max_slope(z) <= 0.7 + 2e-6
    mean = [np.abs(np.diff(z, axis=1)).mean(), np.abs(np.diff(z, axis=0)).mean(),
            np.abs(z[1:, 1:] - z[:-1, :-1]).mean(), np.abs(z[1:, :-1] - z[:-1, 1:]).mean()]
    assert mean[0] / mean[1] == pytest.approx(1.0, abs=0.01)
    assert mean[2] / mean[3] == pytest.approx(1.0, abs=0.01)
    jacobi = _jacobi_collapse(z0, 0.7, 1e-6)
    rms = np.sqrt(np.mean((z - jacobi) ** 2))
    assert rms < 0.15 * np.sqrt(np.mean((z0 - jacobi) ** 2))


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
    # 1-D problem: rows stay identical but for the trace of the row-parity colours of the
    # diagonal links (measured 9.8e-4 m, 1e-5 of the step)
    np.testing.assert_allclose(s.elevation_m, np.broadcast_to(s.elevation_m[0], (n, n)), atol=2e-3)
    with pytest.raises(UserError, match="critical_tangent"):
        degradation.collapse_slopes(s, critical_tangent=0.0)
