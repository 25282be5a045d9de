"""The fast paths of the ejecta-blanketing diffusion kernel give the numbers of the plain one.

Checked against the NumPy twin at the borders and at fractional centres, and, where a
plain scalar path exists, bit for bit against it.
"""

import numpy as np
import pytest

from ctem._kernels import diffusion as diffusion_kernel
from ctem._kernels import stamp
from tests.ctem._paths import CENTRES, window
from tests.reference import diffusion as diffusion_reference


@pytest.mark.parametrize("row_c, col_c", CENTRES)
@pytest.mark.parametrize("reach_px", [30.0, 80.0])  # 63 px wide, or the whole periodic grid
def test_diffusion_gather_matches_reference_and_the_scatter_bit_for_bit(row_c, col_c, reach_px, rng):
    n = 64
    spec = window(n, row_c, col_c, reach_px)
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
