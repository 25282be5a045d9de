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

The same bits on every CPU (issue 13; docs/architecture.md, "Same bits on every CPU"): the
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
* :func:`sin`, :func:`cos` (fdlibm's reduction by pi/2 in three parts and its kernels),
  :func:`arcsin`, :func:`arctan2` (fdlibm's e_asin.c, s_atan.c, e_atan2.c), 1-2 ulp; the
  coefficients are fdlibm's (Sun Microsystems 1993, as in musl's src/math/), whose licence
  asks that its notice be kept: "Copyright (C) 1993 by Sun Microsystems, Inc. All rights
  reserved. Developed at SunSoft, a Sun Microsystems, Inc. business. Permission to use,
  copy, modify, and distribute this software is freely granted, provided that this notice
  is preserved."

The whole-domain forms (:func:`log`, :func:`power`, ... with C99's special values) are what
:mod:`ctem.portable` vectorises for the Python side; ``tests/ctem/test_portable.py`` and
``tests/ctem/test_fastmath.py`` hold their accuracy against numpy and decimal references.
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
def _reduce_log(x):
    """``(m, e)`` with ``x = m 2^e``, ``m`` in ``[1/sqrt(2), sqrt(2))`` (``e`` an int64), from the
    exponent and mantissa bits of a positive, normal, finite float64."""
    bits = _float_bits(x)
    e = (bits >> 52) - 1023
    m = _bits_float((bits & _MANTISSA_MASK) | _EXPONENT_ONE)  # in [1, 2)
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
    return 0.0 if low else p * _bits_float((np.int64(k) + 1023) << 52)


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
#: ``2^20 pi/2``: the domain of :func:`rem_pio2` (and so of :func:`sin` and :func:`cos`).
_TRIG_MAX = 1647099.3291652855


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


# --- Sine, cosine (fdlibm, through musl: src/math/__sin.c, __cos.c, __rem_pio2.c) ------------

#: Reduction by pi/2 (fdlibm e_rem_pio2.c, "medium" case): 53 bits of 2/pi, and pi/2 in
#: three 33-bit parts with their tails (``pio2_1 + pio2_1t = pi/2`` to 85 bits, ...).
_INVPIO2 = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e+00
_PIO2_1T = 6.07710050650619224932e-11
_PIO2_2 = 6.07710050630396597660e-11
_PIO2_2T = 2.02226624879595063154e-21
_PIO2_3 = 2.02226624871116645580e-21
_PIO2_3T = 8.47842766036889956997e-32
#: ``1.5 * 2^52``: adding and subtracting it rounds a float to an integer (ties to even).
_ROUNDER = 6755399441055744.0
#: fdlibm k_sin.c: ``sin x ~ x + S1 x^3 + ... + S6 x^13`` on ``[-pi/4, pi/4]`` (error < 2^-58).
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
#: fdlibm k_cos.c: ``cos x ~ 1 - x^2/2 + C1 x^4 + ... + C6 x^14`` on ``[-pi/4, pi/4]`` (error < 2^-58).
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11


@jit(inline="always")
def _exponent_bits(x):
    return (_float_bits(x) >> 52) & 0x7FF


@jit(inline="always")
def rem_pio2(x):
    """``(n, y0, y1)`` with ``x = n pi/2 + y0 + y1``, ``|y0 + y1| <= ~pi/4``, ``y1`` the tail of ``y0``.

    fdlibm's medium-size reduction (Cody-Waite with three parts of pi/2, a second and a
    third round only where the first cancels): exact to 118-151 bits for ``|x| < 2^20 pi/2``
    (1.6e6), the domain of :func:`sin_acc` and :func:`cos_acc`.
    """
    fn = (x * _INVPIO2 + _ROUNDER) - _ROUNDER
    r = x - fn * _PIO2_1
    w = fn * _PIO2_1T
    y0 = r - w
    j = _exponent_bits(x)
    if j - _exponent_bits(y0) > 16:
        t = r
        w = fn * _PIO2_2
        r = t - w
        w = fn * _PIO2_2T - ((t - r) - w)
        y0 = r - w
        if j - _exponent_bits(y0) > 49:
            t = r
            w = fn * _PIO2_3
            r = t - w
            w = fn * _PIO2_3T - ((t - r) - w)
            y0 = r - w
    return np.int64(fn), y0, (r - y0) - w


@jit(inline="always")
def _sin_kernel(x, y):
    """fdlibm ``__kernel_sin(x, y, 1)``: ``sin(x + y)`` for ``|x| <= ~pi/4``, ``y`` the tail."""
    z = x * x
    w = z * z
    r = _S2 + z * (_S3 + z * _S4) + z * w * (_S5 + z * _S6)
    v = z * x
    return x - ((z * (0.5 * y - v * r) - y) - v * _S1)


@jit(inline="always")
def _cos_kernel(x, y):
    """fdlibm ``__kernel_cos(x, y)``: ``cos(x + y)`` for ``|x| <= ~pi/4``, ``y`` the tail."""
    z = x * x
    w = z * z
    r = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    w = 1.0 - hz
    return w + (((1.0 - w) - hz) + (z * r - x * y))


@jit(inline="always")
def sin_acc(x):
    """``sin x`` [x in rad] within 1 ulp for ``|x| < 1.6e6`` (fdlibm: :func:`rem_pio2`, then
    the sine or cosine kernel of the quadrant)."""
    n, y0, y1 = rem_pio2(x)
    q = n & 3
    k = _cos_kernel(y0, y1) if (q & 1) == 1 else _sin_kernel(y0, y1)
    return -k if q >= 2 else k


@jit(inline="always")
def cos_acc(x):
    """``cos x`` [x in rad] within 1 ulp for ``|x| < 1.6e6`` (fdlibm, as :func:`sin_acc`)."""
    n, y0, y1 = rem_pio2(x)
    q = n & 3
    k = _sin_kernel(y0, y1) if (q & 1) == 1 else _cos_kernel(y0, y1)
    return -k if (q == 1 or q == 2) else k


# --- Arc tangent and arc sine (fdlibm, through musl: src/math/atan.c, atan2.c, asin.c) -------

#: fdlibm s_atan.c: ``atan`` of 0.5, 1, 1.5 and inf, each as hi + lo.
_ATANHI = (4.63647609000806093515e-01, 7.85398163397448278999e-01, 9.82793723247329054082e-01,
           1.57079632679489655800e+00)
_ATANLO = (2.26987774529616870924e-17, 3.06161699786838301793e-17, 1.39033110312309984516e-17,
           6.12323399573676603587e-17)
#: fdlibm s_atan.c: ``atan t ~ t - t^3 (aT0 + aT1 t^2 + ... + aT10 t^20)`` on ``[0, 7/16]``.
_AT = (3.33333333333329318027e-01, -1.99999999998764832476e-01, 1.42857142725034663711e-01,
       -1.11111104054623557880e-01, 9.09088713343650656196e-02, -7.69187620504482999495e-02,
       6.66107313738753120669e-02, -5.83357013379057348645e-02, 4.97687799461593236017e-02,
       -3.65315727442169155270e-02, 1.62858201153657823623e-02)
_PI = 3.1415926535897931160e+00
_PI_LO = 1.2246467991473531772e-16
_PIO2_HI = 1.57079632679489655800e+00
_PIO2_LO = 6.12323399573676603587e-17
_PIO4_HI = 7.85398163397448278999e-01


@jit(inline="always")
def atan_acc(x):
    """``atan x`` [rad] of a finite float64 within 1 ulp (fdlibm s_atan.c: reduction to
    ``[0, 7/16]`` by ``atan`` of 0.5, 1, 1.5 or inf, then an odd polynomial of degree 23)."""
    ax = abs(x)
    if ax >= 7.378697629483821e19:  # 2^66
        return _ATANHI[3] if x > 0.0 else -_ATANHI[3]
    if ax < 0.4375:
        t = x
        ident = -1
    elif ax < 0.6875:
        ident = 0
        t = (2.0 * ax - 1.0) / (2.0 + ax)
    elif ax < 1.1875:
        ident = 1
        t = (ax - 1.0) / (ax + 1.0)
    elif ax < 2.4375:
        ident = 2
        t = (ax - 1.5) / (1.0 + 1.5 * ax)
    else:
        ident = 3
        t = -1.0 / ax
    z = t * t
    w = z * z
    s1 = z * (_AT[0] + w * (_AT[2] + w * (_AT[4] + w * (_AT[6] + w * (_AT[8] + w * _AT[10])))))
    s2 = w * (_AT[1] + w * (_AT[3] + w * (_AT[5] + w * (_AT[7] + w * _AT[9]))))
    if ident < 0:
        return t - t * (s1 + s2)
    hi, lo = (_ATANHI[0], _ATANLO[0]) if ident == 0 else ((_ATANHI[1], _ATANLO[1]) if ident == 1 else (
        (_ATANHI[2], _ATANLO[2]) if ident == 2 else (_ATANHI[3], _ATANLO[3])))
    r = hi - ((t * (s1 + s2) - lo) - t)
    return -r if x < 0.0 else r


@jit(inline="always")
def atan2_acc(y, x):
    """``atan2(y, x)`` [rad] in ``[-pi, pi]`` of finite floats within 2 ulp (fdlibm e_atan2.c:
    the quadrant from the signs, ``atan |y/x|`` by :func:`atan_acc`, pi as hi + lo).
    ``atan2(+-0, x)`` is ``+-0`` for ``x >= +0`` and ``+-pi`` for ``x <= -0``, as numpy."""
    neg_y = _float_bits(y) < 0
    neg_x = _float_bits(x) < 0
    if y == 0.0:
        return (-_PI if neg_y else _PI) if neg_x else y
    if x == 0.0:
        return -_PIO2_HI if neg_y else _PIO2_HI
    k = _exponent_bits(y) - _exponent_bits(x)
    if k > 60:  # |y/x| > 2^60
        z = _PIO2_HI + 0.5 * _PI_LO
        neg_x = False
    elif neg_x and k < -60:  # |y/x| < 2^-60, x < 0
        z = 0.0
    else:
        z = atan_acc(abs(y / x))
    if not neg_x:
        return -z if neg_y else z
    return (z - _PI_LO) - _PI if neg_y else _PI - (z - _PI_LO)


@jit(inline="always")
def asin_acc(x):
    """``asin x`` [rad] for ``|x| <= 1`` within 1 ulp (fdlibm e_asin.c: the rational
    approximation R of ``(asin t - t)/t^3`` on ``[0, 0.5]``, and ``pi/2 - 2 asin(sqrt((1 - |x|)/2))``
    above, with the square root split in hi + lo between 0.5 and 0.975); nan above 1."""
    ax = abs(x)
    if ax >= 1.0:
        return x * _PIO2_HI + x * _PIO2_LO if ax == 1.0 else np.nan
    if ax < 0.5:
        if ax < 1.4901161193847656e-08:  # 2^-26
            return x
        t = x * x
        return x + x * (_asin_p(t) / _asin_q(t))
    t = (1.0 - ax) * 0.5
    p = _asin_p(t)
    q = _asin_q(t)
    s = np.sqrt(t)
    if ax >= 0.975:
        r = _PIO2_HI - (2.0 * (s + s * (p / q)) - _PIO2_LO)
    else:
        f = _bits_float(_float_bits(s) & _HIGH_WORD_MASK)
        c = (t - f * f) / (s + f)
        r = _PIO4_HI - ((2.0 * s * (p / q) - (_PIO2_LO - 2.0 * c)) - (_PIO4_HI - 2.0 * f))
    return r if x > 0.0 else -r


#: The high 32 bits of a float64 (fdlibm's ``SET_LOW_WORD(w, 0)``).
_HIGH_WORD_MASK = -4294967296  # 0xFFFFFFFF00000000 as int64
#: fdlibm e_asin.c: ``R(t) = p(t) / q(t)``, numerator and denominator coefficients.
_PS = (1.66666666666666657415e-01, -3.25565818622400915405e-01, 2.01212532134862925881e-01,
       -4.00555345006794114027e-02, 7.91534994289814532176e-04, 3.47933107596021167570e-05)
_QS = (-2.40339491173441421878e+00, 2.02094576023350569471e+00, -6.88283971605453293030e-01,
       7.70381505559019352791e-02)


@jit(inline="always")
def _asin_p(t):
    return t * (_PS[0] + t * (_PS[1] + t * (_PS[2] + t * (_PS[3] + t * (_PS[4] + t * _PS[5])))))


@jit(inline="always")
def _asin_q(t):
    return 1.0 + t * (_QS[0] + t * (_QS[1] + t * (_QS[2] + t * _QS[3])))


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
    negative = _float_bits(x) < 0  # the sign bit: -0.0 too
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


@jit(inline="always")
def sin(x):
    """``sin x`` [x in rad] within 1 ulp for ``|x| < 2^20 pi/2`` (1.6e6), nan beyond and for inf/nan."""
    return sin_acc(x) if abs(x) < _TRIG_MAX else np.nan


@jit(inline="always")
def cos(x):
    """``cos x`` [x in rad] within 1 ulp for ``|x| < 2^20 pi/2`` (1.6e6), nan beyond and for inf/nan."""
    return cos_acc(x) if abs(x) < _TRIG_MAX else np.nan


@jit(inline="always")
def arcsin(x):
    """``asin x`` [rad] within 1 ulp; nan outside ``[-1, 1]`` and for nan."""
    return asin_acc(x)


@jit(inline="always")
def arctan2(y, x):
    """``atan2(y, x)`` [rad] within 2 ulp, with C's special values for zeros and infinities."""
    if x != x or y != y:
        return x + y
    inf_x = abs(x) == np.inf
    inf_y = abs(y) == np.inf
    if inf_x or inf_y:
        neg_y = _float_bits(y) < 0
        if inf_x and inf_y:
            r = 0.75 * _PI if x < 0.0 else 0.25 * _PI
        elif inf_y:
            r = _PIO2_HI
        else:
            r = _PI if x < 0.0 else 0.0
        return -r if neg_y else r
    return atan2_acc(y, x)


__all__ = ["horner", "log_pos", "exp_std", "pow_pos", "two_product", "two_sum", "log_dd",
           "pow_acc", "exp10", "cbrt_pos", "rem_pio2", "sin_acc", "cos_acc", "atan_acc",
           "atan2_acc", "asin_acc", "log", "log10", "exp",
           "power", "cbrt", "sin", "cos", "arcsin", "arctan2"]
