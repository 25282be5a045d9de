"""Sine, cosine, arc sine and arc tangent as plain arithmetic: the same bits on every CPU.

fdlibm's algorithms (Sun Microsystems 1993, as in musl's src/math/): the reduction by pi/2
in three parts and the polynomial kernels of :func:`sin_acc` and :func:`cos_acc`, and
e_asin.c, s_atan.c, e_atan2.c for :func:`asin_acc`, :func:`atan_acc`, :func:`atan2_acc`;
1-2 ulp. :func:`sin`, :func:`cos`, :func:`arcsin`, :func:`arctan2` add C's special values
(what :mod:`ctem.portable` vectorises; the kernels call them per crater and for undecided
ray pixels). IEEE-754 basic arithmetic and bit casts only, compiled with fastmath off
(:mod:`ctem._kernels.fastmath` says why). The coefficients are fdlibm's, whose licence
asks that its notice be kept: "Copyright (C) 1993 by Sun Microsystems, Inc. All rights
reserved. Developed at SunSoft, a Sun Microsystems, Inc. business. Permission to use,
copy, modify, and distribute this software is freely granted, provided that this notice
is preserved."

Accuracy: ``tests/ctem/test_fastmath.py`` and ``tests/ctem/test_portable.py``.
"""

import numpy as np

from ctem._kernels.bitcast import bits_float, exponent_bits, float_bits
from ctem._numba import jit

#: ``2^20 pi/2``: the domain of :func:`rem_pio2` (and so of :func:`sin` and :func:`cos`).
_TRIG_MAX = 1647099.3291652855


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
    j = exponent_bits(x)
    if j - exponent_bits(y0) > 16:
        t = r
        w = fn * _PIO2_2
        r = t - w
        w = fn * _PIO2_2T - ((t - r) - w)
        y0 = r - w
        if j - exponent_bits(y0) > 49:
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
    neg_y = float_bits(y) < 0
    neg_x = float_bits(x) < 0
    if y == 0.0:
        return (-_PI if neg_y else _PI) if neg_x else y
    if x == 0.0:
        return -_PIO2_HI if neg_y else _PIO2_HI
    k = exponent_bits(y) - exponent_bits(x)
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
        f = bits_float(float_bits(s) & _HIGH_WORD_MASK)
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


# --- Whole-domain forms (C's special values): what ctem.portable vectorises -------------------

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
        neg_y = float_bits(y) < 0
        if inf_x and inf_y:
            r = 0.75 * _PI if x < 0.0 else 0.25 * _PI
        elif inf_y:
            r = _PIO2_HI
        else:
            r = _PI if x < 0.0 else 0.0
        return -r if neg_y else r
    return atan2_acc(y, x)


__all__ = ["rem_pio2", "sin_acc", "cos_acc", "atan_acc", "atan2_acc", "asin_acc", "sin", "cos", "arcsin",
           "arctan2"]
