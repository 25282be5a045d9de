"""Natural logarithm, exponential and power as plain arithmetic, so that pixel loops vectorise.

numba lowers ``np.log`` and ``np.exp`` to calls into the C library, one value at a time:
a loop that calls them is never vectorised (the llvmlite wheels from PyPI have no SVML).
These functions compute the same values from the bits of the float and a polynomial,
with only additions, multiplications, one division and integer shifts, which LLVM turns
into SIMD code inside a simple loop (4 or 8 pixels at a time). Measured here: a loop of
``exp(p * log(q))`` takes 4.7 ns per value instead of 11.6 ns with the library calls
(``benchmarks/bench_kernels.py`` reports what the kernels gain).

Accuracy (``tests/ctem/test_fastmath.py``, against ``np.log``/``np.exp`` on 2e6 points):
:func:`log_pos` within 5e-16 of ``max(1, |ln x|)`` (two or three ulp), :func:`exp_std`
within 4e-16 relative, :func:`pow_pos` within ``(|p ln x| + 2) * 1e-15`` relative (the
error of ``ln x`` times ``p``, as for any ``exp(p ln x)``).

Domains (the callers guarantee them; nothing is checked, for speed): :func:`log_pos`
needs a positive, normal, finite ``x`` (``2.2e-308 <= x < inf``); :func:`exp_std` needs
``y <= 709`` (no overflow) and gives 0 below ``-708`` (where ``e^y`` would be subnormal);
:func:`pow_pos` both.

Algorithms (the textbook ones, e.g. Muller 2016, *Elementary Functions*, 3rd ed., ch. 11):

* ``ln x``: ``x = m 2^e`` with ``m`` in ``[1/sqrt(2), sqrt(2))`` read from the exponent
  and mantissa bits; ``ln m = 2 atanh(s)``, ``s = (m - 1)/(m + 1)``, ``|s| <= 0.1716``,
  summed as the odd series ``2 (s + s^3/3 + ... + s^17/17)`` (truncation below 1e-16);
  ``ln x = e ln 2 + ln m``.
* ``e^y``: ``y = k ln 2 + f`` with ``k = round(y / ln 2)``, ``|f| <= ln(2)/2``, ``ln 2``
  split in two parts (Cody and Waite 1980) so that ``f`` is exact to rounding;
  ``e^f`` from its Taylor series to ``f^13/13!`` (truncation below 2e-16); the factor
  ``2^k`` is built in the exponent bits.
"""

import math

import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from ctem._numba import jit


@intrinsic
def _float_bits(typingctx, x):
    """The IEEE-754 bits of a float64 as an int64 (a bit cast, no conversion)."""
    sig = types.int64(types.float64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return sig, codegen


@intrinsic
def _bits_float(typingctx, b):
    """The float64 whose IEEE-754 bits are the int64 `b` (a bit cast, no conversion)."""
    sig = types.float64(types.int64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return sig, codegen


_MANTISSA_MASK = 0x000FFFFFFFFFFFFF
_EXPONENT_ONE = 0x3FF0000000000000
_SQRT2 = 1.4142135623730951
_LN2 = 0.6931471805599453
_LOG2E = 1.4426950408889634
#: Cody-Waite split of ln 2: the high part has trailing zero bits, so ``k * _LN2_HI`` is exact.
_LN2_HI = 0.6931471803691238
_LN2_LO = 1.9082149292705877e-10
#: Below this argument :func:`exp_std` returns 0 (``e^-708 = 3.3e-308``, just above the subnormals).
_EXP_MIN = -708.0


#: ``1/17, 1/15, ..., 1/3, 1``: the series ``atanh(s)/s = sum s^(2k) / (2k + 1)``, highest power first.
_ATANH_SERIES = tuple(1.0 / (2 * k + 1) for k in range(8, -1, -1))
#: ``1/13!, 1/12!, ..., 1/1!, 1/0!``: the Taylor series of ``e^f``, highest power first.
_EXP_SERIES = tuple(1.0 / math.factorial(k) for k in range(13, -1, -1))


@jit(inline="always")
def horner(x, coeffs):
    """``sum coeffs[i] x^(len - 1 - i)``: the polynomial with coefficients highest power first (Horner)."""
    p = coeffs[0]
    for c in coeffs[1:]:
        p = p * x + c
    return p


@jit(inline="always")
def log_pos(x):
    """``ln x`` [dimensionless] of a positive, normal, finite float64, as plain arithmetic."""
    bits = _float_bits(x)
    e = (bits >> 52) - 1023
    m = _bits_float((bits & _MANTISSA_MASK) | _EXPONENT_ONE)  # in [1, 2)
    big = m > _SQRT2
    m = 0.5 * m if big else m
    e = e + 1 if big else e
    s = (m - 1.0) / (m + 1.0)
    return e * _LN2 + 2.0 * s * horner(s * s, _ATANH_SERIES)


@jit(inline="always")
def exp_std(y):
    """``e^y`` for ``y <= 709`` (0 for ``y < -708``), as plain arithmetic."""
    low = y < _EXP_MIN
    y = _EXP_MIN if low else y
    k = np.floor(y * _LOG2E + 0.5)
    f = (y - k * _LN2_HI) - k * _LN2_LO
    p = horner(f, _EXP_SERIES)
    return 0.0 if low else p * _bits_float((np.int64(k) + 1023) << 52)


@jit(inline="always")
def pow_pos(x, p):
    """``x ** p`` for a positive, normal ``x`` with ``p ln x <= 709`` (0 below ``e^-708``), as plain arithmetic."""
    return exp_std(p * log_pos(x))


__all__ = ["horner", "log_pos", "exp_std", "pow_pos"]
