"""Natural logarithm, exponential and power as plain arithmetic, so that pixel loops vectorise.

numba lowers ``np.log`` and ``np.exp`` to calls into the C library, one value at a time:
a loop that calls them is never vectorised (the llvmlite wheels from PyPI have no SVML).
These functions compute the same values from the bits of the float and a polynomial,
with only additions, multiplications, one division and integer shifts, which LLVM turns
into SIMD code inside a simple loop (4 or 8 pixels at a time). Measured when written: a loop
of ``exp(p * log(q))`` took 4.7 ns per value instead of 11.6 ns with the library calls; on the
2-core AMD EPYC without AVX-512 (2.0 GHz), :func:`pow_pos` takes 21 ns and ``x ** p`` 37 ns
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

The same bits on every CPU (docs/architecture.md, "Same bits on every CPU"): the
C library picks FMA or SSE2 variants of its functions at run time and numpy picks SIMD ones,
so their last bits differ between machines. Everything here is IEEE-754 basic arithmetic
(correctly rounded ``+ - * /`` and ``sqrt``), bit casts and integer operations, compiled
with fastmath off, so that LLVM neither contracts ``a * b + c`` into an FMA nor reorders:
one result on every x86-64 and ARM CPU. Besides the fast forms above (for pixel loops):

* exact blocks: :func:`two_product` (Dekker 1971, Veltkamp's split, no FMA) and
  :func:`two_sum` (Knuth);
* :func:`log_dd`, ``ln x`` as a double-double (2^-56 relative), and from it :func:`log`,
  :func:`log10` (1-2 ulp), :func:`pow_acc` / :func:`power` (``e^(p ln x)`` with ``p ln x``
  carried in double-double: 2-3 ulp whatever ``p ln x``), :func:`exp`, :func:`exp10`,
  :func:`cbrt` (a Newton step with an exact residual, 1 ulp);
* sine, cosine, arc sine and arc tangent (fdlibm's algorithms, 1-2 ulp) are in
  :mod:`ctem._kernels.fastmath_trig`; the bit casts in :mod:`ctem._kernels.bitcast`.

The whole-domain forms (:func:`log`, :func:`power`, ... with C99's special values) are what
:mod:`ctem.portable` vectorises for the Python side; ``tests/ctem/test_portable.py`` and
``tests/ctem/test_fastmath.py`` hold their accuracy against numpy and decimal references.
"""

import math

import numpy as np
from numba import types
from numba.extending import overload

from ctem._kernels.bitcast import bits_float, float_bits
from ctem._numba import jit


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
def _reduce_log(x):
    """``(m, e)`` with ``x = m 2^e``, ``m`` in ``[1/sqrt(2), sqrt(2))`` (``e`` an int64), from the
    exponent and mantissa bits of a positive, normal, finite float64."""
    bits = float_bits(x)
    e = (bits >> 52) - 1023
    m = bits_float((bits & _MANTISSA_MASK) | _EXPONENT_ONE)  # in [1, 2)
    big = m > _SQRT2
    return (0.5 * m if big else m), (e + 1 if big else e)


@jit(inline="always")
def log_pos(x):
    """``ln x`` [dimensionless] of a positive, normal, finite float64, as plain arithmetic."""
    m, e = _reduce_log(x)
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
    return 0.0 if low else p * bits_float((np.int64(k) + 1023) << 52)


@jit(inline="always")
def pow_pos(x, p):
    """``x ** p`` for a positive, normal ``x`` with ``p ln x <= 709`` (0 below ``e^-708``), as plain arithmetic."""
    return exp_std(p * log_pos(x))


# --- Exact products and sums (no fused multiply-add: the same bits on every CPU) -------------

#: Veltkamp's splitting constant ``2^27 + 1``: ``_split`` cuts a float64 into two 26-bit halves.
_SPLITTER = 134217729.0


@jit(inline="always")
def _split(a):
    """``(hi, lo)`` with ``hi + lo == a`` exactly and 26 significant bits each (Veltkamp 1968;
    Dekker 1971). For ``|a| < 2^996`` (no overflow of ``_SPLITTER * a``)."""
    c = _SPLITTER * a
    hi = c - (c - a)
    return hi, a - hi


@jit(inline="always")
def two_product(a, b):
    """``(p, e)`` with ``p = fl(a b)`` and ``p + e == a b`` exactly (Dekker 1971, without FMA)."""
    p = a * b
    ah, al = _split(a)
    bh, bl = _split(b)
    return p, ((ah * bh - p) + ah * bl + al * bh) + al * bl


@jit(inline="always")
def two_sum(a, b):
    """``(s, e)`` with ``s = fl(a + b)`` and ``s + e == a + b`` exactly (Knuth 1969, TwoSum)."""
    s = a + b
    bb = s - a
    return s, (a - (s - bb)) + (b - bb)


# --- Logarithms, power, exponential of base 10 (the accurate forms, for the Python side) -------

#: ``1/25, ..., 1/5, 1/3`` highest power first: ``(atanh(s) - s) / s^3 = sum_k s^(2k) / (2k + 3)``
#: (for ``|s| <= 0.1716`` the first term left out, ``s^24/27``, is below 1e-20 of the sum).
_ATANH_TAIL = tuple(1.0 / (2 * k + 3) for k in range(11, -1, -1))
#: ``ln 10`` rounded, and ``ln 10 - _LN10`` (from the 60-digit decimal value).
_LN10 = 2.302585092994046
_LN10_TAIL = -2.1707562233822494e-16
#: ``1 / ln 10`` rounded, and its tail.
_INV_LN10 = 0.4342944819032518
_INV_LN10_TAIL = 1.098319650216765e-17


@jit(inline="always")
def log_dd(x):
    """``ln x = hi + lo`` as a double-double, for a positive, normal, finite float64.

    As :func:`log_pos` (``x = m 2^e``, ``ln m = 2 atanh(s)``, ``s = (m - 1)/(m + 1)``),
    with the leading term ``2 s`` and ``e ln 2`` carried exactly: ``m + 1`` by
    :func:`two_sum`, the remainder of the division ``f - s (m + 1)`` by
    :func:`two_product` (``f = m - 1`` is exact, Sterbenz), the tail
    ``2 s^3 (1/3 + s^2/5 + ... + s^22/25)`` (``|s| <= 0.1716``: truncation below 1e-21
    relative) in plain arithmetic, ``e ln 2`` by the Cody-Waite split (``e ln2_hi`` exact).
    ``hi + lo`` is within 2^-56 relative of ``ln x`` (1/16 ulp; the rounding of the tail dominates;
    Muller 2016, ch. 11 and 14).
    """
    m, e = _reduce_log(x)
    f = m - 1.0
    a, a_err = two_sum(m, 1.0)
    s = f / a
    p, p_err = two_product(s, a)
    s_lo = (((f - p) - p_err) - s * a_err) / a
    tail = 2.0 * s * (s * s) * horner(s * s, _ATANH_TAIL)
    ef = np.float64(e)
    hi, err = two_sum(ef * _LN2_HI, 2.0 * s)
    return two_sum(hi, err + (ef * _LN2_LO + (2.0 * s_lo + tail)))  # normalised: |lo| <= ulp(hi)/2


_TWO54 = 18014398509481984.0
_SMALLEST_NORMAL = 2.2250738585072014e-308
#: ``ln(largest float64)``: above it e^y is inf.
_EXP_OVERFLOW = 709.782712893384


@jit(inline="always")
def _log_dd_any(x):
    """:func:`log_dd` for any positive finite ``x``, subnormals scaled by ``2^54`` first."""
    if x >= _SMALLEST_NORMAL:
        return log_dd(x)
    hi, lo = log_dd(x * _TWO54)
    hi, err = two_sum(hi, -54.0 * _LN2_HI)  # 54 ln2_hi is exact
    return two_sum(hi, err + (lo - 54.0 * _LN2_LO))


@jit(inline="always")
def _exp_dd(zh, zl):
    """``e^(zh + zl)`` for ``|zl| <= 1e-15 |zh|``: :func:`exp_std` of ``zh`` times ``1 + zl``.
    ``zh`` in ``(709, 709.78]`` is taken as ``2 e^(zh - ln 2)`` (``zh - ln2_hi`` is exact),
    so that :func:`exp_std` does not overflow; above, inf."""
    if zh > 709.0:
        if zh > _EXP_OVERFLOW:
            return np.inf
        r = exp_std(zh - _LN2_HI)
        return (r + r * (zl - _LN2_LO)) * 2.0
    r = exp_std(zh)
    return r + r * zl


@jit(inline="always")
def pow_acc(x, p):
    """``x ** p`` for a positive finite ``x`` within a few ulp while ``|p ln x| < 2^7`` (0 below
    ``e^-708``, inf above the largest float64).

    ``p ln x`` as a double-double (:func:`log_dd`, :func:`two_product`), then
    ``e^(zh) (1 + zl)`` (:func:`exp_std`): unlike :func:`pow_pos` the error does not grow
    with ``|p ln x|`` (Muller 2016, ch. 14: pow through an accurate logarithm).
    """
    hi, lo = _log_dd_any(x)
    zh, z_err = two_product(p, hi)
    return _exp_dd(zh, z_err + p * lo)


@jit(inline="always")
def exp10(y):
    """``10 ** y`` within a few ulp (0 below ``1e-307.5``, inf above the largest float64, nan
    for nan): ``e^(y ln 10)`` with ``y ln 10`` as a double-double."""
    if y != y:
        return y
    zh, z_err = two_product(y, _LN10)
    return _exp_dd(zh, z_err + y * _LN10_TAIL)


@jit(inline="always")
def cbrt_pos(x):
    """``x^(1/3)`` of a positive, normal, finite float64 within 1 ulp: one Newton step
    ``y + (x - y^3) / (3 y^2)`` from ``y =`` :func:`pow_pos` ``(x, 1/3)`` (1e-15 relative),
    with ``x - y^3`` exact (:func:`two_product`; ``x - fl(y^3)`` is exact by Sterbenz)."""
    y = pow_pos(x, 1.0 / 3.0)
    y2, y2_err = two_product(y, y)
    y3, y3_err = two_product(y2, y)
    residual = (x - y3) - (y3_err + y2_err * y)
    return y + residual / (3.0 * y2)


# --- Whole-domain forms (IEEE special values, subnormals): what ctem.portable vectorises ------

@jit(inline="always")
def log(x):
    """``ln x`` within 1 ulp over the whole float64 range: -inf at 0, nan below, inf at inf."""
    if x > 0.0 and x < np.inf:
        hi, lo = _log_dd_any(x)
        return hi + lo
    return -np.inf if x == 0.0 else (x if x == np.inf else np.nan)


@jit(inline="always")
def log10(x):
    """``log10 x`` within 2 ulp over the whole float64 range (special values as :func:`log`)."""
    if x > 0.0 and x < np.inf:
        hi, lo = _log_dd_any(x)
        p, p_err = two_product(hi, _INV_LN10)
        return p + (p_err + (hi * _INV_LN10_TAIL + lo * _INV_LN10))
    return -np.inf if x == 0.0 else (x if x == np.inf else np.nan)


@jit(inline="always")
def exp(y):
    """``e^y`` within 2 ulp: inf above ``ln(max float)``, nan for nan, and 0 below ``-708``
    (results that would be subnormal, below 2.2e-308, are flushed to 0)."""
    if y != y:
        return y
    return _exp_dd(y, 0.0) if y >= _EXP_MIN else 0.0


@jit(inline="always")
def power(x, p):
    """``x ** p`` within a few ulp (:func:`pow_acc`) for every float64 pair, with the special
    values of C's ``pow`` (C99 F.9.4.4): ``x ** 0 = 1 ** p = 1``, nan in gives nan, zeros and
    infinities as C; a negative ``x`` gives a real result only for an integer ``p``; results
    below ``e^-708`` (2.2e-308, the subnormals) are 0."""
    if p == 0.0 or x == 1.0:
        return 1.0
    if x != x or p != p:
        return x + p
    if p == 1.0:
        return x
    ax = abs(x)
    if abs(p) == np.inf:
        if ax == 1.0:
            return 1.0
        return np.inf if (ax > 1.0) == (p > 0.0) else 0.0
    integer = np.floor(p) == p
    odd = integer and abs(p) < 9007199254740992.0 and np.floor(0.5 * p) * 2.0 != p
    negative = float_bits(x) < 0  # the sign bit: -0.0 too
    if ax == 0.0 or ax == np.inf:
        r = np.inf if (ax == 0.0) == (p < 0.0) else 0.0
    elif negative and not integer:
        return np.nan
    else:
        r = pow_acc(ax, p)
    return -r if (negative and odd) else r


@jit(inline="always")
def cbrt(x):
    """``x^(1/3)`` within 1 ulp for every float64 (odd; 0, inf and nan unchanged)."""
    ax = abs(x)
    if not (ax > 0.0 and ax < np.inf):
        return x
    if ax < _SMALLEST_NORMAL:
        r = cbrt_pos(ax * _TWO54) * (1.0 / 262144.0)  # 2^54 = (2^18)^3
    elif ax > 1e300:
        r = cbrt_pos(ax * (1.0 / _TWO54)) * 262144.0  # no overflow of y^3 in cbrt_pos
    else:
        r = cbrt_pos(ax)
    return -r if x < 0.0 else r


# --- Array forms: the common case in SIMD, the rest element by element ----------------------

@jit(inline="always")
def _power_common(x, p):
    """:func:`power` of a positive normal finite ``x`` (not 1) and a finite ``p`` (not 0 or 1)
    with ``p ln x <= 709``, as branch-free arithmetic (selects), so that a loop of it
    vectorises; nan elsewhere (the caller gives those elements to :func:`power`).

    For those arguments :func:`power` is ``pow_acc(x, p)``, i.e. :func:`log_dd`,
    :func:`two_product` and ``r + r zl`` with ``r = exp_std(zh)`` (:func:`_exp_dd` below
    709): the same operations in the same order, so the same bits.
    """
    common = (x >= _SMALLEST_NORMAL) & (x < np.inf) & (x != 1.0) & (abs(p) < np.inf) & (p != 0.0) & (p != 1.0)
    xs = x if common else 2.0  # harmless stand-ins where the result is not used
    ps = p if common else 0.5
    hi, lo = log_dd(xs)
    zh, z_err = two_product(ps, hi)
    r = exp_std(min(zh, 709.0))
    result = r + r * (z_err + ps * lo)
    return result if (common & (zh <= 709.0)) else np.nan


def _item(p, i):
    """``p[i]`` of an array, `p` itself of a number (compiled only: :func:`_item_impl`)."""
    raise NotImplementedError("_item exists only in compiled code (numba overload _item_impl)")


@overload(_item, inline="always")
def _item_impl(p, i):
    if isinstance(p, types.Array):
        return lambda p, i: p[i]
    return lambda p, i: p


@jit
def power_into(x, p, out):
    """``out[i] = power(x[i], p[i])`` for 1-d float64 arrays `x`, `out` and an exponent `p` that
    is an array of the same length or one float, the same bits as :func:`power` element by
    element: one vectorised pass of :func:`_power_common`, then :func:`power` where it gave
    nan (special values, subnormals, overflow: rare)."""
    for i in range(x.shape[0]):
        out[i] = _power_common(x[i], _item(p, i))
    for i in range(x.shape[0]):
        if out[i] != out[i]:
            out[i] = power(x[i], _item(p, i))


@jit(inline="always")
def _cbrt_common(x):
    """:func:`cbrt` of a positive normal ``x <= 1e300`` (where it is :func:`cbrt_pos`), as
    branch-free arithmetic (selects) so that a loop of it vectorises; nan elsewhere (the
    caller gives those elements to :func:`cbrt`)."""
    common = (x >= _SMALLEST_NORMAL) & (x <= 1e300)
    r = cbrt_pos(x if common else 1.0)
    return r if common else np.nan


@jit
def cbrt_into(x, out):
    """``out[i] = cbrt(x[i])`` for 1-d float64 arrays, the same bits as :func:`cbrt` element by
    element: one vectorised pass of :func:`_cbrt_common`, then :func:`cbrt` where it gave nan
    (zeros, negatives, subnormals, infinities, nan, above 1e300)."""
    for i in range(x.shape[0]):
        out[i] = _cbrt_common(x[i])
    for i in range(x.shape[0]):
        if out[i] != out[i]:
            out[i] = cbrt(x[i])


__all__ = ["horner", "log_pos", "exp_std", "pow_pos", "two_product", "two_sum", "log_dd",
           "pow_acc", "exp10", "cbrt_pos", "log", "log10", "exp", "power", "cbrt", "power_into", "cbrt_into"]
