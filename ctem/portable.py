"""Numbers that are the same on every CPU.

numpy chooses SIMD code paths for ``exp``, ``log`` and ``power`` when it starts (AVX-512,
AVX2 or none), and the C library chooses FMA or plain variants of its own; the results
may differ in the last bit between machines. A value that is written into a shipped file
(a preset's class diameters, an interpolated pixel size) or compared with one must not
carry that last bit: :func:`decimal_round` rounds it to a fixed number of significant
decimal digits, so that every machine writes, and reads back, the same literal.
"""

from __future__ import annotations

import numpy as np

#: Significant decimal digits kept by :func:`decimal_round`: 12 keeps every size to
#: 1e-12 relative (far below a pixel) while a last-bit difference (2e-16) only changes
#: the result if the value lies within 2e-16 of a rounding boundary.
PORTABLE_DIGITS = 12


def decimal_round(values, digits: int = PORTABLE_DIGITS):
    """Round `values` to `digits` significant decimal digits (float or float array).

    The rounding goes through the decimal text (``repr`` of ``%.{digits}g``), which is
    exact and does not depend on the CPU.

    Examples
    --------
    >>> decimal_round(0.08397560433906746)
    0.0839756043391
    >>> decimal_round(0.08397560433906742)
    0.0839756043391
    """
    arr = np.asarray(values, dtype=float)
    out = np.array([float(f"{v:.{digits}g}") for v in arr.ravel()]).reshape(arr.shape)
    return float(out) if arr.ndim == 0 else out


__all__ = ["decimal_round", "PORTABLE_DIGITS"]
