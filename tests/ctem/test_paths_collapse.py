"""The fast paths of the slope-collapse kernel give the numbers of the plain one.

Checked against the NumPy twin at the borders and at fractional centres, and, where a
plain scalar path exists, bit for bit against it.
"""

import numpy as np
import pytest

from ctem._kernels import collapse as collapse_kernel
from ctem._kernels import stamp
from tests.ctem._paths import CENTRES, PIX_M, rough_crater_surface, window
from tests.reference import collapse as collapse_reference


@pytest.mark.parametrize("row_c, col_c", CENTRES)
def test_collapse_row_passes_match_reference_and_the_scatter_bit_for_bit(row_c, col_c, rng):
    n = 60
    spec = window(n, row_c, col_c, 20.0)  # 43 px wide: the vectorised row passes
    h, w = spec[stamp.WIN_HEIGHT], spec[stamp.WIN_WIDTH]
    assert w >= collapse_kernel.ROWS_MIN_WIDTH and h < n
    z1 = rough_crater_surface(n, rng)
    e1 = np.abs(rng.normal(scale=3.0, size=(n, n)))
    z2, e2 = z1.copy(), e1.copy()
    i1 = collapse_kernel.collapse_window(z1, e1, spec, PIX_M, 0.7, 1e-6 * PIX_M, 100000, np.full((3, h + 1, w), 9.0))
    i2 = collapse_reference.collapse_window(z2, e2, spec, PIX_M, 0.7, 1e-6 * PIX_M, 100000, None)
    assert 0 < i1 < 100000 and abs(i1 - i2) <= 1
    np.testing.assert_allclose(z1, z2, atol=1e-7)
    np.testing.assert_allclose(e1, e2, atol=1e-7)
    # the same window relaxed by the plain scalar scatter, pass after pass
    z3 = rough_crater_surface(n, np.random.default_rng(0))
    win = z3[np.ix_((spec[0] + np.arange(h)) % n, (spec[1] + np.arange(w)) % n)]
    a, b = win.copy(), win.copy()
    ta, tb = np.zeros((h, w)), np.zeros((h, w))
    limits = (0.7 * PIX_M, 0.7 * PIX_M * np.sqrt(2.0), 1e-6 * PIX_M)
    na = collapse_kernel._collapse_closed(a, np.zeros((h, w)), ta, h, w, *limits, 100000)
    nb = collapse_kernel._collapse_scatter(b, np.zeros((h, w)), tb, h, w, False, False, *limits, 100000)
    assert na == nb > 10
    assert np.array_equal(a, b) and np.array_equal(ta, tb)
