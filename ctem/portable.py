"""Numbers that are the same on every CPU.

numpy chooses SIMD code paths for ``exp``, ``log`` and ``power`` when it starts (its
AVX-512 code uses SVML), and the C library chooses FMA or plain variants of its own
(glibc's ``exp``, ``log``, ``pow``, ``sin`` ... differ in the last bit with and without
FMA); numba's ``np.log`` & co. inside compiled code are calls into that C library. The
results may therefore differ in the last bit between two machines, e.g. two nodes of one
Dask cluster, and a run's draws and craters with them.

This module gives the transcendental functions that a run's data pass through as numpy
ufuncs compiled by numba from :mod:`ctem._kernels.fastmath`: IEEE-754 basic operations
only (``+ - * /``, ``sqrt``, exact bit manipulation), compiled with ``fastmath`` off, so
that LLVM neither fuses multiply-adds nor reorders; the bits are the same on every x86-64
and ARM CPU, whatever its vector width. They broadcast like numpy's functions and give a
float for a scalar. Accuracy against numpy (``tests/ctem/test_portable.py``): ``log``,
``exp``, ``sin``, ``cos``, ``arcsin``, ``arctan2`` within 1-2 ulp, ``log10``, ``exp10``,
``power``, ``cbrt`` within 2-3 ulp; special values as C99 Annex F, except that results
below ``e^-708`` (2.2e-308: subnormals) are 0, and ``sin``/``cos`` are nan for
``|x| >= 2^20 pi/2`` (1.6e6 rad).

:func:`decimal_round` rounds a value that is written into a shipped file (a preset's class
diameters, an interpolated pixel size) to a fixed number of decimal digits, so that every
machine writes, and reads back, the same literal.
"""

from __future__ import annotations

import numba
import numpy as np

from ctem._kernels import fastmath, fastmath_trig

#: ``numba.vectorize`` of every function here: eager float64 signatures, cached on disk, fastmath off.
_UNARY = numba.vectorize(["float64(float64)"], cache=True, nopython=True)
_BINARY = numba.vectorize(["float64(float64, float64)"], cache=True, nopython=True)


@_UNARY
def log(x):
    """Natural logarithm ``ln x`` (:func:`ctem._kernels.fastmath.log`)."""
    return fastmath.log(x)


@_UNARY
def log10(x):
    """Base-10 logarithm (:func:`ctem._kernels.fastmath.log10`)."""
    return fastmath.log10(x)


@_UNARY
def exp(x):
    """``e^x`` (:func:`ctem._kernels.fastmath.exp`)."""
    return fastmath.exp(x)


@_UNARY
def exp10(x):
    """``10^x`` (:func:`ctem._kernels.fastmath.exp10`)."""
    return fastmath.exp10(x)


@_BINARY
def power_ufunc(x, p):
    """``x ** p`` (:func:`ctem._kernels.fastmath.power`) as a ufunc, one element at a time."""
    return fastmath.power(x, p)


#: Arrays of at least this many elements go through :func:`power`'s and :func:`cbrt`'s
#: vectorised kernels.
_POWER_ARRAY_MIN = 64


def _into(kernel, xa, *args):
    """``kernel(x, *args, out)`` of a vectorised ``*_into`` kernel on `xa` flattened; `out` in `xa`'s shape."""
    out = np.empty(xa.shape)
    kernel(np.ascontiguousarray(xa).reshape(-1), *args, out.reshape(-1))
    return out


def power(x, p):
    """``x ** p`` (:func:`ctem._kernels.fastmath.power`), broadcast as numpy's; a float for scalars.

    An array with one exponent, or two arrays of one shape, of :data:`_POWER_ARRAY_MIN`
    elements or more go through :func:`ctem._kernels.fastmath.power_into`, which computes the
    common case in SIMD (a third of :func:`power_ufunc`'s time here) and the rest element by
    element: the same bits as :func:`power_ufunc` (``tests/ctem/test_portable.py``). Anything
    else is :func:`power_ufunc`.
    """
    xa = np.asarray(x, dtype=np.float64)
    pa = np.asarray(p, dtype=np.float64)
    if xa.size >= _POWER_ARRAY_MIN and (pa.ndim == 0 or pa.shape == xa.shape):
        exponent = float(pa) if pa.ndim == 0 else np.ascontiguousarray(pa).reshape(-1)
        return _into(fastmath.power_into, xa, exponent)
    return power_ufunc(xa, pa)


def power_at_least_one(x, p: float) -> np.ndarray:
    """``power(max(x, 1), p)`` for a float exponent `p`, with :func:`power` evaluated only where
    ``x > 1`` (or nan): ``1 ** p`` is 1 exactly (C99 F.9.4.4), so the bits are those of
    :func:`power` everywhere. For the scalings that are 1 below a threshold (the complex-crater
    factor, the rim's reach, the rim height above the transition), where most craters are
    below it."""
    xa = np.maximum(np.asarray(x, dtype=np.float64), 1.0)
    out = np.ones(xa.shape)
    above = ~(xa <= 1.0)
    if above.any():
        out[above] = power(xa[above], float(p))
    return out


@_UNARY
def cbrt_ufunc(x):
    """Cube root (:func:`ctem._kernels.fastmath.cbrt`) as a ufunc, one element at a time."""
    return fastmath.cbrt(x)


def cbrt(x):
    """Cube root (:func:`ctem._kernels.fastmath.cbrt`); a float for scalars. Arrays of
    :data:`_POWER_ARRAY_MIN` elements or more go through :func:`ctem._kernels.fastmath.cbrt_into`
    (the common case in SIMD, the rest element by element): the same bits as
    :func:`cbrt_ufunc` (``tests/ctem/test_portable.py``)."""
    xa = np.asarray(x, dtype=np.float64)
    if xa.size >= _POWER_ARRAY_MIN:
        return _into(fastmath.cbrt_into, xa)
    return cbrt_ufunc(xa)


@_UNARY
def sin(x):
    """Sine of `x` [rad] (:func:`ctem._kernels.fastmath_trig.sin`)."""
    return fastmath_trig.sin(x)


@_UNARY
def cos(x):
    """Cosine of `x` [rad] (:func:`ctem._kernels.fastmath_trig.cos`)."""
    return fastmath_trig.cos(x)


@_UNARY
def arcsin(x):
    """Arc sine [rad] (:func:`ctem._kernels.fastmath_trig.arcsin`)."""
    return fastmath_trig.arcsin(x)


@_BINARY
def arctan2(y, x):
    """``atan2(y, x)`` [rad] in ``[-pi, pi]`` (:func:`ctem._kernels.fastmath_trig.arctan2`)."""
    return fastmath_trig.arctan2(y, x)


def geomspace(start, stop, num: int) -> np.ndarray:
    """`num` numbers from `start` to `stop` (both > 0), evenly spaced in log, as
    ``np.geomspace`` but through :func:`log` and :func:`exp`; the ends are exactly
    `start` and `stop`."""
    out = exp(np.linspace(float(log(start)), float(log(stop)), num))
    if num > 0:
        out[0] = start
    if num > 1:
        out[-1] = stop
    return out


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


__all__ = ["log", "log10", "exp", "exp10", "power", "power_ufunc", "power_at_least_one", "cbrt", "cbrt_ufunc", "sin", "cos", "arcsin", "arctan2", "geomspace",
           "decimal_round", "PORTABLE_DIGITS"]
