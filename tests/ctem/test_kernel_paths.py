"""The fast paths of the terrain kernels: every path gives the numbers of the plain one.

The kernels pick a path by window size (vectorised row passes for collapse, per-cell
gathering for diffusion, sorted ray spans for the ejecta coverage, disk-bounded rows for
the crater form). Each path is checked against the NumPy twin at the borders and at
fractional centres, and, where a plain scalar path exists, bit for bit against it.
"""

import numba
import numpy as np
import pytest

from ctem import ejecta, morphology, scaling
from ctem._kernels import collapse as collapse_kernel
from ctem._kernels import diffusion as diffusion_kernel
from ctem._kernels import ejecta as ejecta_kernel
from ctem._kernels import stamp
from tests.reference import collapse as collapse_reference
from tests.reference import diffusion as diffusion_reference
from tests.reference import ejecta as ejecta_reference
from tests.reference import stamp as stamp_reference

PIX_M = 10.0
CENTRES = [(30.0, 30.0), (0.0, 13.3), (59.9, 7.2), (12.6, 0.07), (20.4, 59.7)]


def _spec(n, row_c, col_c, reach_px):
    spec = np.zeros(stamp.WIN_SIZE, np.int64)
    stamp.window_spec(spec, n, PIX_M, col_c * PIX_M, row_c * PIX_M, reach_px * PIX_M, 1)
    return spec


def _rough_crater_surface(n, rng):
    """Noise plus a steep-walled pit: slopes above repose in a ring and at random spots."""
    rows, cols = np.indices((n, n))
    r_px = np.hypot(rows - n / 2 + 0.3, cols - n / 2 - 0.2)
    return np.where(r_px < n / 5, -3.0 * PIX_M, 0.0) + rng.normal(scale=3.0, size=(n, n))


@pytest.mark.parametrize("row_c, col_c", CENTRES)
def test_collapse_row_passes_match_reference_and_the_scatter_bit_for_bit(row_c, col_c, rng):
    n = 60
    spec = _spec(n, row_c, col_c, 20.0)  # 43 px wide: the vectorised row passes
    h, w = spec[stamp.WIN_HEIGHT], spec[stamp.WIN_WIDTH]
    assert w >= collapse_kernel.ROWS_MIN_WIDTH and h < n
    z1 = _rough_crater_surface(n, rng)
    e1 = np.abs(rng.normal(scale=3.0, size=(n, n)))
    z2, e2 = z1.copy(), e1.copy()
    i1 = collapse_kernel.collapse_window(z1, e1, spec, PIX_M, 0.7, 1e-6 * PIX_M, 100000, np.full((3, h + 1, w), 9.0))
    i2 = collapse_reference.collapse_window(z2, e2, spec, PIX_M, 0.7, 1e-6 * PIX_M, 100000, None)
    assert 0 < i1 < 100000 and abs(i1 - i2) <= 1
    np.testing.assert_allclose(z1, z2, atol=1e-7)
    np.testing.assert_allclose(e1, e2, atol=1e-7)
    # the same window relaxed by the plain scalar scatter, pass after pass
    z3 = _rough_crater_surface(n, np.random.default_rng(0))
    win = z3[np.ix_((spec[0] + np.arange(h)) % n, (spec[1] + np.arange(w)) % n)]
    a, b = win.copy(), win.copy()
    ta, tb = np.zeros((h, w)), np.zeros((h, w))
    limits = (0.7 * PIX_M, 0.7 * PIX_M * np.sqrt(2.0), 1e-6 * PIX_M)
    na = collapse_kernel._collapse_closed(a, np.zeros((h, w)), ta, h, w, *limits, 100000)
    nb = collapse_kernel._collapse_scatter(b, np.zeros((h, w)), tb, h, w, False, False, *limits, 100000)
    assert na == nb > 10
    assert np.array_equal(a, b) and np.array_equal(ta, tb)


@pytest.mark.parametrize("row_c, col_c", CENTRES)
@pytest.mark.parametrize("reach_px", [30.0, 80.0])  # 63 px wide, or the whole periodic grid
def test_diffusion_gather_matches_reference_and_the_scatter_bit_for_bit(row_c, col_c, reach_px, rng):
    n = 64
    spec = _spec(n, row_c, col_c, reach_px)
    h, w = spec[stamp.WIN_HEIGHT], spec[stamp.WIN_WIDTH]
    assert w >= diffusion_kernel.GATHER_MIN_WIDTH
    kappa = rng.uniform(0, 2.5, size=(h, w)) * (rng.random((h, w)) < 0.9)
    if h < n:
        kappa[[0, -1], :] = 0.0
        kappa[:, [0, -1]] = 0.0
    z1 = rng.normal(size=(n, n))
    z2 = z1.copy()
    v0 = z1.sum()
    steps = diffusion_kernel.diffuse_window(z1, spec, kappa, np.empty((2, h, w)))
    assert steps == diffusion_reference.diffuse_window(z2, spec, kappa, None) == int(np.ceil(4 * kappa.max()))
    np.testing.assert_allclose(z1, z2, atol=1e-12)
    assert z1.sum() == pytest.approx(v0, abs=1e-10)
    win = rng.normal(size=(h, w))
    a, b = win.copy(), win.copy()
    periodic = (h == n, w == n)
    out = diffusion_kernel._substeps_gather(a, np.empty((h, w)), kappa, h, w, *periodic, steps)
    diffusion_kernel._substeps_scatter(b, np.empty((h, w)), kappa, h, w, *periodic, steps)
    assert np.array_equal(out, b)


def test_sorted_ray_coverage_equals_the_sum_over_rays(rng):
    cont_m = 100.0
    for _ in range(50):
        reach = cont_m + rng.uniform(0, 300.0, size=20)
        reach[rng.random(20) < 0.2] = cont_m  # rays of zero span carry nothing
        spans, suffix = ejecta_kernel._coverage_tables(reach, cont_m)
        assert np.all(np.diff(spans) >= 0) and suffix[-1] == 0.0
        for l_m in cont_m + rng.uniform(1e-6, 320.0, size=40):
            want = ejecta_kernel.ray_coverage(reach, cont_m, l_m)
            assert ejecta_kernel._coverage(spans, suffix, l_m - cont_m) == pytest.approx(want, rel=1e-13)
    # all rays of equal reach L: c(l) = 1 - (l - l_c)/(L - l_c) exactly, floored at 1/N
    spans, suffix = ejecta_kernel._coverage_tables(np.full(20, 300.0), cont_m)
    assert ejecta_kernel._coverage(spans, suffix, 50.0) == pytest.approx(0.75, rel=1e-14)
    assert ejecta_kernel._coverage(spans, suffix, 199.0) == pytest.approx(1 / 20, rel=1e-14)


@pytest.mark.parametrize("row_c, col_c", [(40.0, 40.0), (0.0, 13.3), (79.9, 0.07), (20.4, 79.7)])
@pytest.mark.parametrize("diameter_m", [15.0, 60.0])  # ray coverage summed over the rays, or from sorted spans
def test_ejecta_window_on_a_larger_grid_matches_reference(row_c, col_c, diameter_m, rng):
    n = 80
    table = ejecta.ejecta_table(0.55)
    form = morphology.crater_dimensions(diameter_m, transition_diameter_m=1e5, pixel_size_m=PIX_M)
    blanket = ejecta.ejecta_blanket(form, diameter_m / 2.5, table)
    rays = ejecta.draw_ray_reaches_m(blanket, rng=rng)
    rays[:4] = blanket.continuous_radius_m
    x_m, y_m = col_c * PIX_M, row_c * PIX_M
    spec = np.zeros(stamp.WIN_SIZE, np.int64)
    stamp.window_spec(spec, n, PIX_M, x_m, y_m, blanket.max_radius_m, 1)
    h, w = spec[stamp.WIN_HEIGHT], spec[stamp.WIN_WIDTH]
    assert (h * w > ejecta_kernel.COVERAGE_TABLE_MIN_PIXELS) == (diameter_m == 60.0)
    got, want = np.full((h + 1, w + 3), 5.0), np.zeros((h, w))
    count = ejecta_kernel.ejecta_window(got, spec, PIX_M, x_m, y_m, blanket.kernel_params(), table.profile, rays)
    assert count == ejecta_reference.ejecta_window(want, spec, PIX_M, x_m, y_m, blanket.kernel_params(),
                                                   table.profile, rays)
    np.testing.assert_allclose(got[:h, :w], want, rtol=1e-12, atol=1e-15)
    assert np.all(got[h:] == 5.0) and np.all(got[:, w:] == 5.0)  # nothing outside the window


def test_disk_columns_hold_every_pixel_of_the_disk(rng):
    for _ in range(200):
        frac, r2_max = rng.random(), rng.uniform(0, 400.0)
        dy2 = rng.uniform(0, r2_max)
        lo, hi = stamp._disk_columns(dy2, r2_max, frac, -100, 100)
        offsets = np.arange(-100, 101)
        inside = offsets[(offsets - frac) ** 2 + dy2 <= r2_max]
        assert lo <= inside.min() and inside.max() <= hi and hi - lo <= inside.size + 3


@pytest.mark.parametrize("row_c, col_c", [(48.0, 48.0), (0.0, 13.3), (95.9, 7.2), (0.3, 95.7)])
def test_form_crater_on_a_larger_grid_matches_reference(row_c, col_c, rng):
    n = 96
    dtr_m = float(scaling.transition_diameter_m(1.62))
    form = morphology.crater_dimensions(400.0, transition_diameter_m=dtr_m, pixel_size_m=PIX_M, side_m=n * PIX_M)
    assert form.reach_m > 0.5 * n * PIX_M  # far periodic images add their rim
    elevation = rng.normal(size=(n, n))
    ejecta_m = np.abs(rng.normal(size=(n, n)))
    tag_id = rng.integers(0, 3, size=(n, n, 3)).astype(np.int32)
    baseline = rng.normal(size=(n, n, 3)).astype(np.float32)
    x_m, y_m = col_c * PIX_M, row_c * PIX_M
    vec = form.kernel_vector(*stamp.mean_plane(elevation, PIX_M, x_m, y_m, form.radius_m))
    e2, j2, b2 = elevation.copy(), ejecta_m.copy(), baseline.copy()
    stamp.form_crater(elevation, ejecta_m, tag_id, baseline, PIX_M, x_m, y_m, vec)
    stamp_reference.form_crater(e2, j2, tag_id, b2, PIX_M, x_m, y_m, vec)
    np.testing.assert_allclose(elevation, e2, rtol=0, atol=1e-10)
    np.testing.assert_allclose(ejecta_m, j2, rtol=0, atol=1e-10)
    np.testing.assert_allclose(baseline, b2, rtol=0, atol=2e-5)


def test_azimuth_estimate_is_within_its_tolerance(rng):
    dy, dx = rng.normal(size=(2, 200000)) * rng.choice([1e-3, 1.0, 300.0], size=(2, 200000))
    axes = np.array([1.0, -1.0, 0.0, 0.0, 1.0, -1.0, 1.0, -1.0, 0.5, -2.0])
    dy = np.concatenate([dy, axes, axes[::-1]])
    dx = np.concatenate([dx, axes[::-1], axes])
    got = np.array([ejecta_kernel._azimuth_estimate(a, b) for a, b in zip(dy, dx)])
    want = np.arctan2(dy, dx) + np.pi
    nonzero = (dy != 0) | (dx != 0)
    err = np.abs(got - want)[nonzero]
    err = np.minimum(err, 2 * np.pi - err)  # +pi and -pi are the same direction
    assert err.max() <= ejecta_kernel.AZIMUTH_TOLERANCE / 4
    assert np.all(got[~nonzero] == -1.0)


@numba.njit
def _in_ray_plain(dy, dx, l_m, cont_m, ray_reach_m, sector):
    """The v1.1 ray test with np.arctan2, as the kernel had it before the estimate (compiled,
    so that its atan2 is the kernel's: numpy's may differ in the last bit)."""
    phi = np.arctan2(dy, dx) + np.pi
    j = min(int(phi / sector), ray_reach_m.size - 1)
    u = abs(phi - (j + 0.5) * sector) / (0.5 * sector)
    return not l_m > cont_m + (ray_reach_m[j] - cont_m) * (1.0 - u)


def test_ray_test_with_the_azimuth_estimate_is_the_plain_one(rng):
    num_rays, cont_m = 20, 50.0
    sector = 2 * np.pi / num_rays
    reach = cont_m + rng.uniform(0, 150.0, size=num_rays)
    reach[:3] = cont_m
    # random pixels, and pixels placed on the ray edges and the sector edges (+- rounding)
    phi = rng.uniform(0, 2 * np.pi, 30000)
    l_m = cont_m + rng.uniform(1e-9, 150.0, 30000)
    j = np.minimum((phi / sector).astype(int), num_rays - 1)
    u = rng.random(3000)
    phi_edge = (j[:3000] + 0.5 + 0.5 * u * rng.choice([-1, 1], 3000)) * sector
    l_edge = cont_m + (reach[j[:3000]] - cont_m) * (1 - u) * (1 + rng.choice([-1, 0, 1], 3000) * 1e-15)
    phi = np.concatenate([phi, phi_edge, np.arange(num_rays + 1) * sector + rng.normal(scale=1e-7, size=num_rays + 1)])
    l_m = np.concatenate([l_m, l_edge, cont_m + rng.uniform(0, 150.0, num_rays + 1)])
    dx, dy = -l_m * np.cos(phi), -l_m * np.sin(phi)  # arctan2(dy, dx) + pi = phi
    got = [ejecta_kernel._in_ray(a, b, c, cont_m, reach, sector) for a, b, c in zip(dy, dx, l_m)]
    want = [_in_ray_plain(a, b, c, cont_m, reach, sector) for a, b, c in zip(dy, dx, l_m)]
    assert got == want
    assert 0.1 < np.mean(want) < 0.9
