"""The CPU-independent ufuncs of :mod:`ctem.portable` (issue 13): accuracy against numpy in
ulp, against decimal references, exact identities and C99's special values."""

from decimal import Decimal, localcontext

import numpy as np
import pytest

from ctem import portable

TINY = np.finfo(float).tiny
BIG = np.finfo(float).max


def _ulp(got, want):
    """Largest ``|got - want|`` in units of the last place of `want` (finite `want` only)."""
    return float(np.max(np.abs(got - want) / np.spacing(np.abs(want))))


@pytest.fixture(scope="module")
def wide():
    """Positive floats over the whole normal range, and around 1."""
    rng = np.random.default_rng(13)
    return np.concatenate([np.exp(rng.uniform(-705.0, 705.0, 200_000)), rng.uniform(0.5, 2.0, 100_000),
                           [TINY, BIG, 1.0, 2.0, 0.5, np.sqrt(2.0), np.nextafter(1.0, 0.0), np.nextafter(1.0, 2.0)]])


@pytest.mark.parametrize("name, reference, bound", [("log", np.log, 1), ("log10", np.log10, 2),
                                                    ("cbrt", np.cbrt, 4)])
def test_logarithms_and_cube_root_within_a_few_ulp_of_numpy(name, reference, bound, wide):
    """(glibc's own ``cbrt`` is within 4 ulp: libm-test-ulps of x86_64; see the decimal test.)"""
    assert _ulp(getattr(portable, name)(wide), reference(wide)) <= bound
    assert portable.log(1.0) == 0.0 and portable.log10(1000.0) == 3.0 and portable.cbrt(27.0) == 3.0


def test_cube_root_within_one_ulp_of_the_decimal_one(rng):
    x = np.exp(rng.uniform(-700.0, 700.0, 500))
    with localcontext() as ctx:
        ctx.prec = 40
        want = np.array([float((Decimal(float(v)).ln() / 3).exp()) for v in x])
    assert _ulp(portable.cbrt(x), want) <= 1


def test_exponentials_within_a_few_ulp_of_numpy(rng):
    y = np.concatenate([rng.uniform(-708.0, 709.7, 200_000), rng.uniform(-1.0, 1.0, 100_000), [709.78, -708.0]])
    assert _ulp(portable.exp(y), np.exp(y)) <= 1
    z = np.concatenate([rng.uniform(-307.0, 308.0, 200_000), np.arange(-20.0, 21.0)])
    assert _ulp(portable.exp10(z), 10.0**z) <= 2
    assert portable.exp(0.0) == 1.0 and portable.exp10(0.0) == 1.0


@pytest.mark.parametrize("p", [-1.0 / 3.0, 0.41, -0.508, 2.1, -3.25, 0.301, 1.613, 20.0, 3.0, -11.0])
def test_power_within_three_ulp_of_numpy_whatever_the_size_of_p_ln_x(p, rng):
    x = np.exp(rng.uniform(-30.0, 30.0, 100_000))
    assert _ulp(portable.power(x, p), x**p) <= 3


def test_power_against_decimal_references(rng):
    """``x ** p`` to 40 digits (``Decimal.ln`` and ``exp`` are correctly rounded): at most 2 ulp."""
    x = np.exp(rng.uniform(-200.0, 200.0, 400))
    p = rng.uniform(-3.0, 3.0, 400)
    got = portable.power(x, p)
    with localcontext() as ctx:
        ctx.prec = 40
        want = np.array([float((Decimal(float(p[i])) * Decimal(float(x[i])).ln()).exp()) for i in range(x.size)])
    assert _ulp(got, want) <= 2


def test_trigonometric_functions_within_one_ulp_of_numpy(rng):
    a = np.concatenate([rng.uniform(-7.0, 7.0, 200_000), rng.uniform(-1e6, 1e6, 50_000),
                        np.pi / 4 * np.arange(-16, 17), [1e-300, 1.5e6]])
    assert _ulp(portable.sin(a), np.sin(a)) <= 1
    assert _ulp(portable.cos(a), np.cos(a)) <= 1
    s = np.concatenate([rng.uniform(-1.0, 1.0, 200_000), [-1.0, 1.0, 0.5, -0.5, 0.975, 1e-20]])
    assert _ulp(portable.arcsin(s), np.arcsin(s)) <= 1
    y, x = rng.normal(size=(2, 200_000)) * np.exp(rng.uniform(-50.0, 50.0, (2, 200_000)))
    assert _ulp(portable.arctan2(y, x), np.arctan2(y, x)) <= 2


def test_exact_identities():
    assert portable.sin(0.0) == 0.0 and portable.cos(0.0) == 1.0
    assert portable.arcsin(1.0) == np.pi / 2 and portable.arcsin(-1.0) == -np.pi / 2
    assert portable.arctan2(1.0, 1.0) == np.pi / 4 and portable.arctan2(0.0, -1.0) == np.pi
    assert portable.power(2.0, 10.0) == 1024.0 and portable.power(4.0, 0.5) == 2.0
    x = np.geomspace(1e-3, 1e3, 50)
    assert np.array_equal(portable.power(x, 1.0), x) and np.all(portable.power(x, 0.0) == 1.0)
    assert _ulp(portable.exp(portable.log(x)), x) <= 4  # the log's ulp times |ln x| <= 7, plus exp's


def test_special_values_follow_c99():
    inf, nan = np.inf, np.nan
    with np.errstate(all="ignore"):
        for name, args in [("log", ([0.0, -0.0, -1.0, inf, nan, 5e-324],)), ("log10", ([0.0, -1.0, inf, 1e-310],)),
                           ("exp", ([-inf, inf, nan, 710.0, -745.0 + 0.1],)), ("cbrt", ([0.0, -8.0, inf, -inf, 1e-310],)),
                           ("sin", ([inf, nan],)), ("cos", ([-inf],)), ("arcsin", ([1.5, -2.0, nan],))]:
            x = np.array(args[0])
            got, want = getattr(portable, name)(x), getattr(np, name)(x)
            subnormal = (np.abs(want) < TINY) & (want != 0)  # results below e^-708 are flushed to 0
            want = np.where(subnormal, 0.0, want)
            close = np.isclose(got, want, rtol=1e-15, atol=0.0) | (np.isnan(got) & np.isnan(want))
            assert np.all(close | (got == want)), (name, x, got, want)
        xs = np.array([0.0, -0.0, 1.0, -1.0, 2.0, -2.0, 0.5, inf, -inf, nan, 1e-310])
        ps = np.array([0.0, -0.0, 1.0, -1.0, 2.0, 3.0, -3.0, 0.5, -0.5, inf, -inf, nan])
        x, p = np.meshgrid(xs, ps)
        got, want = portable.power(x, p), np.power(x, p)
        assert np.all((got == want) | (np.isnan(got) & np.isnan(want)) | np.isclose(got, want, rtol=1e-15, atol=0.0))
        for y in (0.0, -0.0, 1.0, -1.0, inf, -inf, nan):
            for xx in (0.0, -0.0, 1.0, -1.0, inf, -inf, nan):
                g, w = portable.arctan2(y, xx), np.arctan2(y, xx)
                assert (g == w and np.signbit(g) == np.signbit(w)) or (np.isnan(g) and np.isnan(w)), (y, xx, g, w)


def test_ufunc_behaviour_and_geomspace():
    """Scalars give a float, arrays broadcast; geomspace matches numpy's to 1e-14 with exact ends."""
    assert isinstance(portable.log(2.0), float)
    assert portable.power(np.arange(1.0, 4.0)[:, None], np.array([1.0, 2.0])).shape == (3, 2)
    g = portable.geomspace(0.3, 6.0, 48)
    assert g[0] == 0.3 and g[-1] == 6.0 and g.size == 48
    assert np.allclose(g, np.geomspace(0.3, 6.0, 48), rtol=1e-14, atol=0.0)
    assert np.array_equal(portable.geomspace(2.0, 5.0, 1), [2.0])


@pytest.mark.parametrize("shape", [(5000,), (40, 125)])
def test_power_on_arrays_has_the_bits_of_the_ufunc_element_by_element(shape, rng):
    """portable.power sends arrays through vectorised kernels (the common case in SIMD, the rest
    element by element): the same bits as the ufunc, special values, subnormals and overflow
    included, for one exponent and for an array of them."""
    n = int(np.prod(shape))
    x = np.exp(rng.uniform(-745.0, 709.0, n))  # subnormal to overflowing powers
    specials = np.array([0.0, -0.0, 1.0, -1.0, -2.0, -3.5, np.inf, -np.inf, np.nan, 5e-310, 2.2250738585072014e-308])
    x[::7] = rng.choice(specials, x[::7].size)
    p = rng.uniform(-4.0, 4.0, n)
    p[::11] = rng.choice(np.array([0.0, -0.0, 1.0, 2.0, -1.0, 3.0, np.inf, -np.inf, np.nan]), p[::11].size)
    x, p = x.reshape(shape), p.reshape(shape)
    for got, want in ((portable.power(x, p), portable.power_ufunc(x, p)),
                      (portable.power(x, 0.41), portable.power_ufunc(x, 0.41)),
                      (portable.power(x, -1.0 / 3.0), portable.power_ufunc(x, -1.0 / 3.0)),
                      (portable.power(np.abs(x), 3.0), portable.power_ufunc(np.abs(x), 3.0))):
        assert got.shape == want.shape
        np.testing.assert_array_equal(got.view(np.int64), want.view(np.int64))
    assert isinstance(portable.power(2.0, 0.5), float)
    small = x.reshape(-1)[:5]  # below the kernels' size: the ufunc itself
    np.testing.assert_array_equal(portable.power(small, 0.41), portable.power_ufunc(small, 0.41))


@pytest.mark.parametrize("shape", [(5000,), (40, 125)])
def test_cbrt_on_arrays_has_the_bits_of_the_ufunc_element_by_element(shape, rng):
    """portable.cbrt sends arrays through a vectorised kernel (the positive normal values up to
    1e300 in SIMD, the rest element by element): the same bits as the ufunc, for every sign and
    magnitude and the special values."""
    n = int(np.prod(shape))
    x = np.exp(rng.uniform(-745.0, 709.0, n)) * rng.choice(np.array([1.0, -1.0]), n)
    specials = np.array([0.0, -0.0, 1.0, -1.0, np.inf, -np.inf, np.nan, 5e-310, -5e-310, 2.2250738585072014e-308,
                         1e300, np.nextafter(1e300, np.inf), 1.7e308, 27.0])
    x[::7] = rng.choice(specials, x[::7].size)
    x = x.reshape(shape)
    got, want = portable.cbrt(x), portable.cbrt_ufunc(x)
    assert got.shape == want.shape
    np.testing.assert_array_equal(got.view(np.int64), want.view(np.int64))
    assert portable.cbrt(27.0) == 3.0 and portable.cbrt(-8.0) == -2.0
    small = x.reshape(-1)[:5]  # below the kernel's size: the ufunc itself
    np.testing.assert_array_equal(portable.cbrt(small).view(np.int64), portable.cbrt_ufunc(small).view(np.int64))


def test_power_at_least_one_has_the_bits_of_power_of_the_clipped_value(rng):
    """portable.power_at_least_one(x, p) evaluates power only where x > 1 (or nan): the bits
    of power(max(x, 1), p) everywhere, on both sides of 1, at 1, at 0, inf and nan."""
    x = np.exp(rng.uniform(-5.0, 5.0, 3000))
    x[::9] = rng.choice(np.array([1.0, np.nextafter(1.0, 2.0), np.nextafter(1.0, 0.0), 0.0, np.inf, np.nan]),
                        x[::9].size)
    for p in (0.179, 1.0 / 3.0, -0.5, 2.0):
        want = portable.power(np.maximum(x, 1.0), p)
        np.testing.assert_array_equal(portable.power_at_least_one(x, p).view(np.int64), want.view(np.int64))
    below = rng.uniform(0.0, 1.0, 100)
    assert np.array_equal(portable.power_at_least_one(below, 0.3), np.ones(100))
    assert float(portable.power_at_least_one(8.0, 1.0 / 3.0)) == float(portable.power(8.0, 1.0 / 3.0))
