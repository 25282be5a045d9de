"""Compiled p-score, the scalar twin of :func:`ctem.countability.p_score`.

``packed`` is :meth:`ctem.countability.CountabilityParams.as_array`:
``[c0_d, c1_d, c2_d, zero_below, one_above, c0_s, c1_s, one_below, zero_above, threshold]``.
The NumPy twin is :func:`ctem.countability.p_score` itself (there is no separate file in
``tests/reference/``); ``tests/ctem/test_countability.py`` compares the two on random
``R_d, R_sigma`` and the paper's parameters.
"""

import numpy as np

from ctem._numba import jit


@jit
def p_depth_nb(r_d, packed):
    """p_d(R_d), paper Eq. 15, clipped to [0, 1]; NaN gives NaN."""
    if np.isnan(r_d):
        return np.nan
    if r_d <= packed[3]:
        return 0.0
    if r_d >= packed[4]:
        return 1.0
    p = packed[0] + packed[1] * r_d + packed[2] * r_d * r_d
    return min(max(p, 0.0), 1.0)


@jit
def p_shape_nb(r_sigma, packed):
    """p_sigma(R_sigma), paper Eq. 16, clipped to [0, 1]; NaN gives NaN."""
    if np.isnan(r_sigma):
        return np.nan
    if r_sigma <= packed[7]:
        return 1.0
    if r_sigma >= packed[8]:
        return 0.0
    p = packed[5] + packed[6] * r_sigma
    return min(max(p, 0.0), 1.0)


@jit
def p_score_nb(r_d, r_sigma, packed):
    """min(p_d, p_sigma); NaN if either measure is NaN."""
    a = p_depth_nb(r_d, packed)
    b = p_shape_nb(r_sigma, packed)
    if np.isnan(a) or np.isnan(b):
        return np.nan
    return min(a, b)
