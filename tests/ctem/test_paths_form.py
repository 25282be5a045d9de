"""The fast paths of the crater-form kernel give the numbers of the plain one.

Checked against the NumPy twin at the borders and at fractional centres, and, where a
plain scalar path exists, bit for bit against it.
"""

import numpy as np
import pytest

from ctem import morphology, scaling
from ctem._kernels import stamp
from tests.ctem._paths import PIX_M
from tests.reference import stamp as stamp_reference


def test_wrap_is_python_modulo_near_and_far_from_the_grid():
    # the window indices next to the grid (one compare) and far beyond it (the division)
    for n in (1, 2, 7, 64, 1000):
        for i in list(range(-3 * n - 2, 3 * n + 3)) + [-(2**40) - 3, 2**40 + 5]:
            assert stamp.wrap(i, n) == i % n, (i, n)


@pytest.mark.parametrize("strict", [False, True])
def test_row_runs_hold_exactly_the_pixels_of_the_disk(strict, rng):
    """A run is the set the per-pixel test accepts, also for radii that fall on a pixel
    (r^2 an integer plus the row's dy^2) and for rows that only touch the disk."""
    offsets = np.arange(-100, 101)
    for case in range(600):
        frac = rng.random() if case % 3 else 0.0
        dy = rng.integers(-20, 21) - (rng.random() if case % 2 else 0.0)
        dy2 = dy * dy
        r2 = dy2 + (rng.integers(0, 300) if case % 4 == 0 else rng.uniform(-5.0, 300.0))
        lo, hi = sorted(rng.integers(-100, 101, size=2))
        r2_pixels = (offsets - frac) ** 2 + dy2
        inside = offsets[((r2_pixels < r2) if strict else (r2_pixels <= r2)) & (offsets >= lo) & (offsets <= hi)]
        a, b = stamp.row_run(dy2, r2, frac, lo, hi, strict)
        if inside.size:
            assert (a, b) == (inside.min(), inside.max())
        else:
            assert a > b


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
    vec = form.kernel_record(*stamp.mean_plane(elevation, PIX_M, x_m, y_m, form.radius_m))
    e2, j2, b2 = elevation.copy(), ejecta_m.copy(), baseline.copy()
    stamp.form_crater(elevation, ejecta_m, tag_id, baseline, PIX_M, x_m, y_m, vec)
    stamp_reference.form_crater(e2, j2, tag_id, b2, PIX_M, x_m, y_m, vec)
    np.testing.assert_allclose(elevation, e2, rtol=0, atol=1e-10)
    np.testing.assert_allclose(ejecta_m, j2, rtol=0, atol=1e-10)
    np.testing.assert_allclose(baseline, b2, rtol=0, atol=2e-5)
