"""Shared set-up of the kernel fast-path tests (``test_paths_*.py``)."""

import numpy as np
import pytest

from ctem._kernels import diffusion as diffusion_kernel
from ctem._kernels import stamp
from tests.reference import diffusion as diffusion_reference

PIX_M = 10.0
CENTRES = [(30.0, 30.0), (0.0, 13.3), (59.9, 7.2), (12.6, 0.07), (20.4, 59.7)]


def window(n, row_c, col_c, reach_px):
    spec = np.zeros(stamp.WIN_SIZE, np.int64)
    stamp.window_spec(spec, n, PIX_M, col_c * PIX_M, row_c * PIX_M, reach_px * PIX_M, 1)
    return spec


def rough_crater_surface(n, rng):
    """Noise plus a steep-walled pit: slopes above repose in a ring and at random spots."""
    rows, cols = np.indices((n, n))
    r_px = np.hypot(rows - n / 2 + 0.3, cols - n / 2 - 0.2)
    return np.where(r_px < n / 5, -3.0 * PIX_M, 0.0) + rng.normal(scale=3.0, size=(n, n))


def assert_diffusion_matches_twin(n, spec, kappa, rng, volume_atol):
    """Diffusion of a random ``n x n`` surface on the window ``spec`` with ``kappa``: the kernel
    equals its twin (sub-steps ``ceil(4 max K)``, elevations to 1e-12) and keeps the volume to
    ``volume_atol``. Returns the number of sub-steps."""
    h, w = spec[stamp.WIN_HEIGHT], spec[stamp.WIN_WIDTH]
    z1 = rng.normal(size=(n, n))
    z2 = z1.copy()
    v0 = z1.sum()
    steps = diffusion_kernel.diffuse_window(z1, spec, kappa, np.empty((2, h, w)))
    assert steps == diffusion_reference.diffuse_window(z2, spec, kappa, None) == int(np.ceil(4 * kappa.max()))
    np.testing.assert_allclose(z1, z2, atol=1e-12)
    assert z1.sum() == pytest.approx(v0, abs=volume_atol)
    return steps
