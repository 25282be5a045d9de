"""The fast paths of the ejecta-blanket kernel give the numbers of the plain one.

Checked against the NumPy twin at the borders and at fractional centres, and, where a
plain scalar path exists, bit for bit against it.
"""

import numba
import numpy as np
import pytest

from ctem import ejecta, morphology
from ctem._kernels import ejecta as ejecta_kernel
from ctem._kernels import stamp
from tests.ctem._paths import PIX_M
from tests.reference import ejecta as ejecta_reference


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
