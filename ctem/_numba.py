"""The one place that decides how ctem kernels are compiled.

Every compiled kernel in :mod:`ctem._kernels` uses :data:`jit`. Kernels compile on
their first call and ``cache=True`` stores the machine code on disk, so later
processes skip compilation. ``fastmath`` stays off so that kernels agree, to
rounding, with their NumPy twins in ``tests/reference/``. ``error_model="numpy"``: a float
division by zero gives inf or nan as in NumPy instead of raising; the Python error model
puts a zero test before every division, which keeps LLVM from vectorising any loop that
divides (the kernels' results are the same bits either way; their preconditions exclude
division by zero).
"""

import functools

import numba

#: Decorator for every kernel: ``numba.njit(cache=True, nogil=True, fastmath=False, error_model="numpy")``.
jit = functools.partial(numba.njit, cache=True, nogil=True, fastmath=False, error_model="numpy")

__all__ = ["jit"]
