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
import os

#: Busy-wait iterations of an idle OpenMP worker before it sleeps (libgomp's
#: ``GOMP_SPINCOUNT``), set for numba's OpenMP threading layer unless the user set it; it is
#: read once, when libgomp loads at the first parallel kernel, so it is set here, before.
#: libgomp's default (300000 when the threads fit the cores) keeps the idle kernel thread
#: spinning, at normal priority, through the Python work between two batches, which is
#: when the drawing threads (nice 19, ``ctem.run.loop``) are meant to use that core: on a
#: 256^2 Sinus Medii run (10 M impacts, 2-core AMD EPYC) libgomp's spinning was 10 % of the
#: CPU samples (``perf``). With 10000 the run took 58.0, 51.5 and 49.4 s against 63.4, 55.7
#: and 51.8 s with the default, each pair run back to back (the loop's wait for the drawing
#: threads about halved); the 512^2 test of seed 2 (122 M impacts) 624 s against 660 s
#: (``benchmarks/bench_sinus_medii.py``, the same code, the default forced by the variable);
#: 1000 was no better; a 1000^2 Mare Nostrum run showed no difference within its spread
#: (10-30 % on that machine). The schedule and the surface are the same either way.
GOMP_SPINCOUNT = "10000"
os.environ.setdefault("GOMP_SPINCOUNT", GOMP_SPINCOUNT)

import numba  # noqa: E402  (after the environment above)
import numpy as np  # noqa: E402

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
