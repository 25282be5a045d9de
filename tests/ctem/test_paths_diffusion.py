"""The fast paths of the ejecta-blanketing diffusion kernel give the numbers of the plain one.

Checked against the NumPy twin at the borders and at fractional centres, and, where a
plain scalar path exists, bit for bit against it.
"""

import numpy as np
import pytest

from ctem._kernels import diffusion as diffusion_kernel
from ctem._kernels import stamp
from tests.ctem._paths import CENTRES, assert_diffusion_matches_twin, window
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
    steps = assert_diffusion_matches_twin(n, spec, kappa, rng, volume_atol=1e-10)
    win = rng.normal(size=(h, w))
    a, b = win.copy(), win.copy()
    periodic = (h == n, w == n)
    out = diffusion_kernel._substeps_gather(a, np.empty((h, w)), kappa, h, w, *periodic, steps)
    diffusion_kernel._substeps_scatter(b, np.empty((h, w)), kappa, h, w, *periodic, steps)
    assert np.array_equal(out, b)


@pytest.mark.parametrize("row_c, col_c", CENTRES)
def test_diffusion_on_a_rayed_blanket_visits_only_active_cells_bit_for_bit(row_c, col_c, rng):
    """A blanket of wedges with gaps (as the rays leave) and zero corners: the runs of active
    cells give the numbers of the scatter over every cell, and the twin's."""
    n = 64
    spec = window(n, row_c, col_c, 25.0)
    h, w = spec[stamp.WIN_HEIGHT], spec[stamp.WIN_WIDTH]
    assert h < n and w >= diffusion_kernel.GATHER_MIN_WIDTH
    rows, cols = np.indices((h, w))
    dy, dx = rows - h / 2 + 0.3, cols - w / 2 - 0.2
    r = np.hypot(dx, dy)
    wedge = np.mod(np.arctan2(dy, dx) * 10 / np.pi, 2.0) < 0.7  # 10 rays, 35 % of the azimuth
    kappa = np.where((r < 6) | ((r < 12.5) & wedge), rng.uniform(0.1, 20.0, size=(h, w)), 0.0)
    kappa[h // 2, :] = 0.0  # a row cut in two
    assert h * w * np.ceil(4 * kappa.max()) >= diffusion_kernel.ACTIVE_RUNS_MIN_WORK  # the runs are used
    runs = diffusion_kernel._active_runs(kappa, h, w)
    assert runs.shape[0] > h // 2 and np.sum(runs[:, 2] - runs[:, 1] + 1) < 0.6 * h * w
    z1 = rng.normal(size=(n, n))
    z2 = z1.copy()
    steps = diffusion_kernel.diffuse_window(z1, spec, kappa, np.empty((2, h, w)))
    diffusion_reference.diffuse_window(z2, spec, kappa, None)
    np.testing.assert_allclose(z1, z2, atol=1e-12)
    win = rng.normal(size=(h, w))
    a, b = win.copy(), win.copy()
    out = diffusion_kernel._substeps_gather(a, np.empty((h, w)), kappa, h, w, False, False, steps)
    diffusion_kernel._substeps_scatter(b, np.empty((h, w)), kappa, h, w, False, False, steps)
    assert np.array_equal(out, b)


@pytest.mark.parametrize("row_c, col_c", CENTRES)
@pytest.mark.parametrize("reach_px, spread", [(3.0, 1.5), (9.0, 4.0), (9.0, 0.0), (80.0, 12.0)])
def test_diffusion_under_a_blanket_on_its_box_has_the_bits_of_the_whole_window(row_c, col_c, reach_px, spread, rng):
    """diffusion.diffuse_blanket diffuses only the box of the cells with ejecta, widened by one
    cell (the whole axis where the window is periodic): the bits of K over the whole window
    through diffuse_window, every cell of the grid, a blanket of no cells included."""
    n = 64
    spec = window(n, row_c, col_c, reach_px)
    h, w = spec[stamp.WIN_HEIGHT], spec[stamp.WIN_WIDTH]
    rows, cols = np.indices((h, w))
    r = np.hypot(rows - h / 2 + 0.3, cols - w / 2 - 0.2)
    thickness = np.where((r < spread) & (rng.random((h, w)) < 0.7), rng.uniform(1e-4, 0.3, (h, w)), 0.0)
    soften, px = 2.0, 3.6
    z_box = rng.normal(size=(n, n))
    z_all = z_box.copy()
    kappa_all = soften * thickness / px
    want = diffusion_kernel.diffuse_window(z_all, spec, kappa_all, np.empty((2, h, w)))
    before = spec.copy()
    got = diffusion_kernel.diffuse_blanket(z_box, spec, thickness, soften, px, np.empty((h, w)), np.empty((2, h, w)))
    assert got == want and np.array_equal(spec, before)
    np.testing.assert_array_equal(z_box.view(np.int64), z_all.view(np.int64))
    assert (got == 0) == (spread == 0.0)
