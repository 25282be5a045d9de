"""The fast paths of the slope-collapse kernel give the numbers of the plain one, bit for bit.

The closed-window path (vectorised colour runs on the box of the moved pixels, grown by
``BOX_GROWTH_PX``) and the periodic path (scalar, wrap-around colours) are checked
against the NumPy twin (whole window every pass) at the borders, at fractional centres
and on windows that span a periodic axis of odd and even length.
"""

import numpy as np
import pytest

from ctem._kernels import collapse as collapse_kernel
from ctem._kernels import stamp
from tests.ctem._paths import CENTRES, PIX_M, rough_crater_surface, window
from tests.reference import collapse as collapse_reference


def _both(z, e, spec, work_shape):
    z1, e1, z2, e2 = z.copy(), e.copy(), z.copy(), e.copy()
    i1 = collapse_kernel.collapse_window(z1, e1, spec, PIX_M, 0.7, 1e-6 * PIX_M, 100000, np.full(work_shape, 9.0))
    i2 = collapse_reference.collapse_window(z2, e2, spec, PIX_M, 0.7, 1e-6 * PIX_M, 100000, None)
    return (i1, z1, e1), (i2, z2, e2)


@pytest.mark.parametrize("row_c, col_c", CENTRES)
def test_collapse_box_passes_match_the_whole_window_twin_bit_for_bit(row_c, col_c, rng):
    n = 60
    spec = window(n, row_c, col_c, 20.0)  # 43 px: the box shrinks inside the window
    h, w = spec[stamp.WIN_HEIGHT], spec[stamp.WIN_WIDTH]
    assert h < n and w < n
    z = rough_crater_surface(n, rng)
    e = np.abs(rng.normal(scale=3.0, size=(n, n)))
    (i1, z1, e1), (i2, z2, e2) = _both(z, e, spec, (3, h + 1, w + 2))
    assert i1 == i2 > collapse_kernel.GENTLE_PASSES
    assert np.array_equal(z1, z2) and np.array_equal(e1, e2)
    # only the window changed, and the ejecta cover changed as much as the elevation where it stays > 0
    rows, cols = (spec[0] + np.arange(h)) % n, (spec[1] + np.arange(w)) % n
    outside = np.ones((n, n), bool)
    outside[np.ix_(rows, cols)] = False
    assert np.array_equal(z1[outside], z[outside]) and np.array_equal(e1[outside], e[outside])
    kept = e1 > 0
    np.testing.assert_allclose((e1 - e)[kept], (z1 - z)[kept], atol=1e-12)
    assert np.all(e1 >= 0)


@pytest.mark.parametrize("n, rows_periodic", [(41, True), (40, True), (41, False), (40, False)])
def test_collapse_periodic_windows_match_the_twin_bit_for_bit(n, rows_periodic, rng):
    # a window that spans the whole grid (odd n: wrap-around colours) or only its columns
    spec = np.zeros(stamp.WIN_SIZE, np.int64)
    spec[stamp.WIN_N] = n
    spec[stamp.WIN_ROW0] = 0 if rows_periodic else n - 7  # rows n-7 .. n-1, 0 .. 21 (wraps)
    spec[stamp.WIN_COL0] = 5
    spec[stamp.WIN_HEIGHT] = n if rows_periodic else 29
    spec[stamp.WIN_WIDTH] = n
    h, w = spec[stamp.WIN_HEIGHT], n
    z = rough_crater_surface(n, rng)
    e = np.abs(rng.normal(scale=3.0, size=(n, n)))
    (i1, z1, e1), (i2, z2, e2) = _both(z, e, spec, (3, h, w))
    assert i1 == i2 > collapse_kernel.GENTLE_PASSES
    assert np.array_equal(z1, z2) and np.array_equal(e1, e2)
    assert z1.sum() == pytest.approx(z.sum(), abs=1e-9 * n * n)


@pytest.mark.parametrize("row_c, col_c", CENTRES)
def test_the_steep_link_precheck_agrees_with_the_first_pass(row_c, col_c, rng):
    """Small windows (most craters) are first scanned for a too-steep link straight on the
    grid, across the wrapped borders; with none, the kernel returns 0 passes as the twin
    does, and with one (placed at each corner of the window in turn) it relaxes."""
    n = 60
    spec = window(n, row_c, col_c, 3.0)
    h, w = spec[stamp.WIN_HEIGHT], spec[stamp.WIN_WIDTH]
    rows = (spec[stamp.WIN_ROW0] + np.arange(h)) % n
    cols = (spec[stamp.WIN_COL0] + np.arange(w)) % n
    gentle = rng.uniform(0.0, 0.3 * PIX_M, size=(n, n))  # every slope below 0.7 by far
    (i1, z1, _), (i2, _, _) = _both(gentle, np.zeros((n, n)), spec, (3, h, w))
    assert i1 == i2 == 0 and np.array_equal(z1, gentle)
    for a, b in ((0, 0), (0, w - 1), (h - 1, 0), (h - 1, w - 1)):
        z = gentle.copy()
        z[rows[a], cols[b]] += 2.0 * PIX_M  # steep against its neighbours inside the window
        assert collapse_kernel._any_steep(z, spec[0], spec[1], h, w, n, 0.7 * PIX_M, 0.7 * np.sqrt(2) * PIX_M,
                                          1e-6 * PIX_M)
        (i1, z1, e1), (i2, z2, e2) = _both(z, np.zeros((n, n)), spec, (3, h, w))
        assert i1 == i2 > 0 and np.array_equal(z1, z2) and np.array_equal(e1, e2)
