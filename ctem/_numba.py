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
import numpy as np

#: Decorator for every kernel: ``numba.njit(cache=True, nogil=True, fastmath=False, error_model="numpy")``.
jit = functools.partial(numba.njit, cache=True, nogil=True, fastmath=False, error_model="numpy")



def record(dtype: np.dtype, **fields) -> np.void:
    """One record of the structured `dtype` (a kernel's named-record argument, such as
    ``ctem._kernels.stamp.FORM_DTYPE``) with the given fields; every field must be given."""
    missing = set(dtype.names) - set(fields)
    unknown = set(fields) - set(dtype.names)
    if missing or unknown:
        raise ValueError(f"fields: missing {sorted(missing)}, unknown {sorted(unknown)} for a record of "
                         f"{list(dtype.names)}")
    out = np.zeros(1, dtype=dtype)[0]
    for name, value in fields.items():
        out[name] = value
    return out


__all__ = ["jit", "record"]
