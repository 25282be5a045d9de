"""Shared set-up of the kernel fast-path tests (``test_paths_*.py``)."""

import numpy as np

from ctem._kernels import stamp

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
