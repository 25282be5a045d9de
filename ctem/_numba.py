"""The one place that decides how ctem kernels are compiled.

Every compiled kernel in :mod:`ctem._kernels` uses :data:`jit`. Kernels compile on
their first call and ``cache=True`` stores the machine code on disk, so later
processes skip compilation. ``fastmath`` stays off so that kernels agree, to
rounding, with their NumPy twins in ``tests/reference/``.
"""

import functools

import numba

#: Decorator for every kernel: ``numba.njit(cache=True, nogil=True, fastmath=False)``.
jit = functools.partial(numba.njit, cache=True, nogil=True, fastmath=False)

__all__ = ["jit"]
