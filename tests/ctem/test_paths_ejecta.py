"""The fast paths of the ejecta-blanket kernel give the numbers of the plain one.

Checked against the NumPy twin at the borders and at fractional centres, and, where a
plain scalar path exists, bit for bit against it.
"""

import numba
import numpy as np
import pytest

from ctem import ejecta, morphology
from ctem._kernels import ejecta as ejecta_kernel
from ctem._kernels import ejecta_deposit, ejecta_rays
from ctem._kernels import fastmath_trig
from ctem._kernels import stamp
from tests.ctem._paths import PIX_M
from tests.reference import ejecta as ejecta_reference


def test_branch_free_profile_equals_profile_thickness(rng):
    # the clamped, unsigned-index interpolation gives profile_thickness's value, also beyond both ends
    table = ejecta.ejecta_table(0.55)
    prof = table.profile
    centres = prof[0] + prof[1] * np.arange(prof.size - 2)
    l_m = np.concatenate([np.exp(rng.uniform(centres[0] - 2, centres[-1] + 2, 5000)), np.exp(centres)])
    for lm in l_m:
        want = ejecta_deposit.profile_thickness(prof, np.log(lm))
        got = ejecta_deposit.profile_at(prof, ejecta_deposit.bin_position(lm, 0.0, prof))
        assert got == pytest.approx(want, rel=1e-13, abs=0.0)
    # exactly the end values outside the table
    assert ejecta_deposit.profile_at(prof, ejecta_deposit.bin_position(1e-6, 0.0, prof)) == prof[2]
    assert ejecta_deposit.profile_at(prof, ejecta_deposit.bin_position(1e9, 0.0, prof)) == prof[-1]


def _blanket_and_spec(n, diameter_m, row_c, col_c, rng, num_rays=ejecta.NUM_RAYS):
    table = ejecta.ejecta_table(0.55)
    form = morphology.crater_dimensions(diameter_m, transition_diameter_m=1e5, pixel_size_m=PIX_M)
    blanket = ejecta.ejecta_blanket(form, diameter_m / 2.5, table)
    rays = ejecta.draw_ray_reaches_m(blanket, rng=rng, num_rays=num_rays)
    spec = np.zeros(stamp.WIN_SIZE, np.int64)
    stamp.window_spec(spec, n, PIX_M, col_c * PIX_M, row_c * PIX_M, blanket.max_radius_m, 1)
    return table, blanket, rays, spec


@pytest.mark.parametrize("num_rays", [1, 2, 3, 7, 20, 21])
def test_sector_partition_for_any_number_of_rays_matches_reference(num_rays, rng):
    # odd and even N: the sector holding azimuth 0 lies on both sides of the centre row
    n = 64
    for row_c, col_c in [(31.5, 20.25), (0.0, 63.9), (17.0, 0.0), (63.99, 40.4)]:
        table, blanket, rays, spec = _blanket_and_spec(n, 90.0, row_c, col_c, rng, num_rays)
        h, w = spec[stamp.WIN_HEIGHT], spec[stamp.WIN_WIDTH]
        assert h * w >= ejecta_kernel.SECTOR_PARTITION_MIN_PIXELS
        args = (spec, PIX_M, col_c * PIX_M, row_c * PIX_M, blanket.kernel_record(), table.profile, rays)
        got, want = np.zeros((h, w)), np.zeros((h, w))
        count = ejecta_kernel.ejecta_window(got, *args)
        assert count == ejecta_reference.ejecta_window(want, *args)
        assert np.array_equal(got != 0, want != 0)  # the same pixels receive ejecta
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=0.0)


# The reference twin's ray coverage and profile (plain NumPy), compiled so that the plain
# rule below runs at grid sizes where the row passes and interval searches take over.
_ray_coverage_plain = numba.njit(ejecta_reference.ray_coverage)
_profile_thickness_plain = numba.njit(ejecta_reference.profile_thickness)


@numba.njit
def _plain_window(window, spec, pixel_size_m, x_m, y_m, params, profile, ray_reach_m):
    """The blanket's rule pixel by pixel, written apart from the kernel: every offset within
    l_max (bounds from ``ceil(l_max)`` alone), the ray test with np.arctan2, and the twin's
    ray coverage and profile (tests/reference/ejecta.py)."""
    n, row0, col0 = spec[stamp.WIN_N], spec[stamp.WIN_ROW0], spec[stamp.WIN_COL0]
    h, w = spec[stamp.WIN_HEIGHT], spec[stamp.WIN_WIDTH]
    window[:h, :w] = 0.0
    rt_m, scale_m, inner_m, cont_m, max_m = params[0], params[1], params[2], params[3], params[4]
    sector = 2.0 * np.pi / ray_reach_m.size
    row_c, col_c = y_m / pixel_size_m, x_m / pixel_size_m
    row_f, col_f = int(np.floor(row_c)), int(np.floor(col_c))
    r2_in, r2_max = (inner_m / pixel_size_m) ** 2, (max_m / pixel_size_m) ** 2
    reach = int(np.ceil(max_m / pixel_size_m)) + 1
    count = 0
    for k in range(-reach, reach + 1):
        for l in range(-reach, reach + 1):
            dy, dx = k - (row_c - row_f), l - (col_c - col_f)
            r2 = dx * dx + dy * dy
            if r2 < r2_in or r2 > r2_max:
                continue
            a, b = (row_f + k - row0) % n, (col_f + l - col0) % n
            if a >= h or b >= w:  # a landing pixel outside the window: the twin's window is wrong
                return -1
            l_m = np.sqrt(r2) * pixel_size_m
            coverage = 1.0
            if l_m > cont_m:
                if not _in_ray_plain(dy, dx, l_m, cont_m, ray_reach_m, sector):
                    continue
                coverage = _ray_coverage_plain(ray_reach_m, cont_m, l_m)
            thick_m = scale_m * _profile_thickness_plain(profile, np.log(l_m / rt_m))
            window[a, b] += thick_m / coverage
            count += 1
    return count


def _assert_plain_rule(spec, row_c, col_c, blanket, table, rays):
    """The kernel's window equals :func:`_plain_window`'s: the same pixels, the same count, the
    thickness to rounding. Returns the kernel's window, its count and the call's arguments."""
    h, w = spec[stamp.WIN_HEIGHT], spec[stamp.WIN_WIDTH]
    args = (spec, PIX_M, col_c * PIX_M, row_c * PIX_M, blanket.kernel_record(), table.profile, rays)
    got, plain = np.full((h, w), np.nan), np.zeros((h, w))
    count = ejecta_kernel.ejecta_window(got, *args)
    assert count == _plain_window(plain, *args)
    assert np.array_equal(got != 0, plain != 0)
    np.testing.assert_allclose(got, plain, rtol=1e-12, atol=0.0)
    return got, count, args


@pytest.mark.parametrize("diameter_m", [8.0, 30.0, 80.0])
def test_row_passes_equal_the_plain_per_pixel_rule(diameter_m, rng):
    # random fractional centres, integer centres (the row and column through the centre) and
    # a blanket wider than the grid: the same pixels, the same count, the thickness to rounding
    n = 48
    centres = [tuple(rng.uniform(0, n, 2)) for _ in range(5)] + [(24.0, 7.0), (0.0, 0.0), (47.0, 12.5)]
    for row_c, col_c in centres:
        table, blanket, rays, spec = _blanket_and_spec(n, diameter_m, row_c, col_c, rng)
        h, w = spec[stamp.WIN_HEIGHT], spec[stamp.WIN_WIDTH]
        # the path this diameter is meant to take, at every centre: sector partition at 80 m
        assert (h * w >= ejecta_kernel.SECTOR_PARTITION_MIN_PIXELS) == (diameter_m == 80.0)
        # and the 80 m blanket reaches beyond half the grid: it wraps onto itself
        assert (blanket.max_radius_m > 0.5 * n * PIX_M) == (diameter_m == 80.0)
        _assert_plain_rule(spec, row_c, col_c, blanket, table, rays)


@pytest.mark.parametrize("row_c, col_c", [(40.0, 40.0), (0.0, 13.3), (79.9, 0.07), (20.4, 79.7)])
@pytest.mark.parametrize("diameter_m", [15.0, 80.0])  # pixel by pixel, or the row passes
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
    assert (h * w >= ejecta_kernel.SECTOR_PARTITION_MIN_PIXELS) == (diameter_m == 80.0)
    got, want = np.full((h + 1, w + 3), 5.0), np.zeros((h, w))
    count = ejecta_kernel.ejecta_window(got, spec, PIX_M, x_m, y_m, blanket.kernel_record(), table.profile, rays)
    assert count == ejecta_reference.ejecta_window(want, spec, PIX_M, x_m, y_m, blanket.kernel_record(),
                                                   table.profile, rays)
    np.testing.assert_allclose(got[:h, :w], want, rtol=1e-12, atol=1e-15)
    assert np.all(got[h:] == 5.0) and np.all(got[:, w:] == 5.0)  # nothing outside the window


def test_azimuth_estimate_is_within_its_tolerance(rng):
    dy, dx = rng.normal(size=(2, 200000)) * rng.choice([1e-3, 1.0, 300.0], size=(2, 200000))
    axes = np.array([1.0, -1.0, 0.0, 0.0, 1.0, -1.0, 1.0, -1.0, 0.5, -2.0])
    dy = np.concatenate([dy, axes, axes[::-1]])
    dx = np.concatenate([dx, axes[::-1], axes])
    got = np.array([ejecta_rays.azimuth_estimate(a, b) for a, b in zip(dy, dx)])
    want = np.arctan2(dy, dx) + np.pi
    nonzero = (dy != 0) | (dx != 0)
    err = np.abs(got - want)[nonzero]
    err = np.minimum(err, 2 * np.pi - err)  # +pi and -pi are the same direction
    assert err.max() <= ejecta_rays.AZIMUTH_TOLERANCE / 4
    assert np.all(got[~nonzero] == -1.0)


@numba.njit
def _in_ray_plain(dy, dx, l_m, cont_m, ray_reach_m, sector):
    """The v1.1 ray test with atan2, as the kernel had it before the estimate (with the
    kernel's atan2, fastmath's: numpy's or the C library's may differ in the last bit)."""
    phi = fastmath_trig.arctan2(dy, dx) + np.pi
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
    got = [ejecta_rays.in_ray(a, b, c, cont_m, reach, sector) for a, b, c in zip(dy, dx, l_m)]
    want = [_in_ray_plain(a, b, c, cont_m, reach, sector) for a, b, c in zip(dy, dx, l_m)]
    assert got == want
    assert 0.1 < np.mean(want) < 0.9


def _wide_rays(blanket, num_rays, rng):
    """Ray reaches with long rays (so that the row segments are searched, not classified),
    some of zero span and some reaching l_max."""
    cont_m, max_m = blanket.continuous_radius_m, blanket.max_radius_m
    rays = cont_m + (max_m - cont_m) * rng.uniform(0.3, 1.0, num_rays)
    if num_rays >= 3:
        rays[rng.integers(num_rays)] = cont_m
        rays[rng.integers(num_rays)] = max_m
    return rays


@pytest.mark.parametrize("num_rays", [1, 2, 3, 7, 20, 21])
def test_interval_search_equals_the_plain_per_pixel_rule(num_rays, rng):
    # kites wide enough that the landing interval of a row segment is searched from one
    # landing pixel (convexity) instead of classifying every pixel: random and integer
    # centres, centres on the border, a window narrower and one wider than the grid
    diameter_m = 500.0
    table = ejecta.ejecta_table(0.55)
    form = morphology.crater_dimensions(diameter_m, transition_diameter_m=1e5, pixel_size_m=PIX_M)
    blanket = ejecta.ejecta_blanket(form, diameter_m / 2.5, table)
    max_px = blanket.max_radius_m / PIX_M
    assert (blanket.max_radius_m - blanket.continuous_radius_m) / PIX_M > 3 * ejecta_kernel.SEARCH_MIN_PIXELS
    for n in (384, 256):
        centres = [tuple(rng.uniform(0, n, 2)) for _ in range(2)] + [(float(n // 2), 37.0), (0.0, n - 0.5)]
        for row_c, col_c in centres:
            rays = _wide_rays(blanket, num_rays, rng)
            spec = np.zeros(stamp.WIN_SIZE, np.int64)
            stamp.window_spec(spec, n, PIX_M, col_c * PIX_M, row_c * PIX_M, blanket.max_radius_m, 1)
            h, w = spec[stamp.WIN_HEIGHT], spec[stamp.WIN_WIDTH]
            assert (h == n) == (2 * max_px + 3 > n)  # n = 256: the blanket wraps onto itself
            got, count, args = _assert_plain_rule(spec, row_c, col_c, blanket, table, rays)
            if n == 256 and row_c == 0.0:  # and the twin, on the wrapped blanket (it counts cells, not updates)
                want = np.zeros((h, w))
                assert 0 < ejecta_reference.ejecta_window(want, *args) <= count
                np.testing.assert_allclose(got, want, rtol=1e-12, atol=0.0)


def test_interval_search_on_many_random_craters(rng):
    # fractional centres, random sizes and ray counts; equality of the landing pixels with the
    # plain rule is what the convexity argument of ejecta_window (Notes) promises
    n = 320
    table = ejecta.ejecta_table(0.55)
    total = 0
    for _ in range(24):
        diameter_m = rng.uniform(250.0, 700.0)
        form = morphology.crater_dimensions(diameter_m, transition_diameter_m=1e5, pixel_size_m=PIX_M)
        blanket = ejecta.ejecta_blanket(form, diameter_m / 2.5, table)
        rays = _wide_rays(blanket, int(rng.integers(3, 25)), rng)
        row_c, col_c = rng.uniform(0, n, 2)
        spec = np.zeros(stamp.WIN_SIZE, np.int64)
        stamp.window_spec(spec, n, PIX_M, col_c * PIX_M, row_c * PIX_M, blanket.max_radius_m, 1)
        _, count, _ = _assert_plain_rule(spec, row_c, col_c, blanket, table, rays)
        total += count
    assert total > 24 * 20000


@pytest.mark.parametrize("num_rays", [1, 2, 20])
def test_run_coverage_from_sorted_spans_equals_ray_coverage(num_rays, rng):
    # monotone runs (both directions) crossing several spans, spans <= 0 among the rays, and
    # distances on a span exactly: the sorted-span sum gives the twin's ray coverage to rounding
    cont_m = 40.0
    for _ in range(20):
        reach_m = cont_m + rng.uniform(-20.0, 300.0, num_rays)
        reach_m[0] = max(reach_m[0], cont_m + 1.0)
        table = np.empty((2, num_rays + 1))
        num_spans = ejecta_rays.ray_span_table(reach_m, cont_m, table)
        assert num_spans == np.count_nonzero(reach_m > cont_m)
        assert np.all(np.diff(table[0, :num_spans]) >= 0.0) and table[0, num_spans] == np.inf
        lm = np.sort(np.concatenate([rng.uniform(cont_m, cont_m + 350.0, 300), reach_m[reach_m > cont_m]]))
        for run in (lm, lm[::-1].copy()):
            cover = np.empty(run.size)
            ejecta_rays.run_coverage(run, cover, run.size, cont_m, table, num_spans, num_rays)
            want = ejecta_reference.ray_coverage(reach_m, cont_m, run)
            np.testing.assert_allclose(cover, want, rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("num_rays", [1, 8, 20])
def test_ray_reaches_from_the_draws_are_those_drawn_in_python(num_rays, rng):
    # the impact loop makes each crater's reaches from its rays' uniform draws; they are
    # ctem.ejecta.draw_ray_reaches_m's, bit for bit, for the same draws (l_c + (l_max - l_c) u)
    for diameter_m in (0.9, 7.0, 90.0):
        _, blanket, _, _ = _blanket_and_spec(64, diameter_m, 31.5, 20.25, rng)
        state = rng.bit_generator.state
        want = ejecta.draw_ray_reaches_m(blanket, rng=rng, num_rays=num_rays)
        rng.bit_generator.state = state
        u = rng.random(num_rays)
        got = np.full(num_rays, np.nan)
        ejecta_kernel.ray_reaches_m(blanket.kernel_record(), u, got)
        assert np.array_equal(got, want)
        assert (got >= blanket.continuous_radius_m).all() and (got < blanket.max_radius_m).all()
