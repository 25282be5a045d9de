"""The arithmetic logarithm, exponential and power of :mod:`ctem._kernels.fastmath`.

They replace the C library inside pixel loops, so they must give the library's values to
a few ulp over their whole stated domain, and the loops that use them must vectorise.
"""

import re

import numba
import numpy as np
import pytest

from ctem._numba import jit
from ctem._kernels import fastmath, fastmath_trig


@jit
def _apply(kind, x, p, out):
    for i in range(x.size):
        if kind == 0:
            out[i] = fastmath.log_pos(x[i])
        elif kind == 1:
            out[i] = fastmath.exp_std(x[i])
        else:
            out[i] = fastmath.pow_pos(x[i], p)


def _pow_loop(x, p, out):
    for i in range(x.size):
        out[i] = fastmath.pow_pos(x[i], p)


def _run(kind, x, p=0.0):
    out = np.empty_like(x)
    _apply(kind, x, p, out)
    return out


def test_log_matches_numpy_over_the_whole_normal_range(rng):
    x = np.concatenate([np.exp(rng.uniform(-708.0, 709.0, 10**6)), rng.uniform(0.5, 2.0, 10**6),
                        [np.finfo(float).tiny, np.finfo(float).max, 1.0, 2.0, 0.5, np.sqrt(2.0),
                         np.nextafter(np.sqrt(2.0), 2.0), np.nextafter(1.0, 0.0), np.nextafter(1.0, 2.0)]])
    got, want = _run(0, x), np.log(x)
    assert np.max(np.abs(got - want) / np.maximum(1.0, np.abs(want))) < 5e-16
    assert _run(0, np.array([1.0]))[0] == 0.0


def test_exp_matches_numpy_over_its_domain(rng):
    y = np.concatenate([rng.uniform(-708.0, 709.0, 10**6), rng.uniform(-1.0, 1.0, 10**6), [-708.0, 0.0, 709.0]])
    got, want = _run(1, y), np.exp(y)
    assert np.max(np.abs(got / want - 1.0)) < 4e-16
    assert _run(1, np.array([0.0]))[0] == 1.0
    assert np.all(_run(1, np.array([-708.5, -1e4, -np.inf])) == 0.0)  # no wrapped exponent bits below e^-708


@pytest.mark.parametrize("p", [4.2 / 2, 20.0, 2.0, -1.5, 0.5])
def test_pow_matches_numpy(p, rng):
    x = np.exp(rng.uniform(-30.0, 30.0, 10**5))
    got, want = _run(2, x, p), x**p
    assert np.max(np.abs(got / want - 1.0) / (np.abs(p * np.log(x)) + 2.0)) < 1e-15


def _recurrence_loop(x, p, out):
    out[0] = x[0]
    for i in range(1, x.size):
        out[i] = out[i - 1] * x[i] + p  # each step needs the last: no packed arithmetic possible


def _vector_body(py_func):
    """The loop vectoriser's ``vector.body`` block of `py_func`'s own compiled function (LLVM IR),
    or None: compiled with the kernels' options, no cache (cached code has no IR)."""
    f = numba.njit(error_model="numpy")(py_func)
    x = np.linspace(0.1, 1.0, 64)
    f(x, 2.1, np.empty_like(x))
    ir = f.inspect_llvm(f.signatures[0])
    # the native function, not its cpython/cfunc wrappers
    defs = [m for m in re.finditer(r"^define [^\n]*@\"?(_ZN[^\"(\s]*)\"?\(.*?^\}", ir, re.M | re.S)
            if py_func.__name__ in m.group(1) and not m.group(1).startswith("_ZN7cpython")]
    assert len(defs) == 1, [m.group(1) for m in defs]
    block = re.search(r"^vector\.body:(.*?)(?=^[\w.]+:|\Z)", defs[0].group(0), re.M | re.S)
    return None if block is None else block.group(1)


def test_a_loop_of_pow_vectorises():
    """The point of the module: LLVM's loop vectoriser turns the loop of pow_pos into packed
    double arithmetic (a ``vector.body`` block of ``<N x double>`` multiplies and adds)."""
    body = _vector_body(_pow_loop)
    assert body is not None
    assert re.search(r"= (fmul|fadd|fsub|call [^\n]*@llvm\.fmuladd)[^\n]*<\d+ x double>", body)
    # and no library function in it: LLVM also "vectorises" calls to exp, log or pow, which the
    # back end then splits into one C library call per element; only one-instruction intrinsics
    calls = set(re.findall(r"call [^@\n]*@([\w.]+)", body))
    single = ("floor", "ceil", "trunc", "rint", "round", "fabs", "copysign", "fmuladd", "fma",
              "minnum", "maxnum")
    assert all(re.fullmatch(rf"llvm\.({'|'.join(single)})\.v\d+f64", c) for c in calls), calls
    # the check can fail: a recurrence has no vector body
    assert _vector_body(_recurrence_loop) is None


# --- The CPU-independent forms (issue 13): exact building blocks, against decimal references ---

from decimal import Decimal, localcontext  # noqa: E402
from fractions import Fraction  # noqa: E402


@jit
def _dd_apply(kind, a, b, hi, lo):
    for i in range(a.size):
        if kind == 0:
            hi[i], lo[i] = fastmath.two_product(a[i], b[i])
        elif kind == 1:
            hi[i], lo[i] = fastmath.two_sum(a[i], b[i])
        else:
            hi[i], lo[i] = fastmath.log_dd(a[i])


def _dd(kind, a, b=None):
    hi, lo = np.empty_like(a), np.empty_like(a)
    _dd_apply(kind, a, a if b is None else b, hi, lo)
    return hi, lo


def test_two_product_and_two_sum_are_exact(rng):
    """``p + e`` equals the exact product / sum (rational arithmetic), with no fused multiply-add."""
    a = rng.normal(size=2000) * np.exp(rng.uniform(-300, 300, 2000))
    b = rng.normal(size=2000) * np.exp(rng.uniform(-300, 300, 2000))
    for kind, op in ((0, lambda x, y: x * y), (1, lambda x, y: x + y)):
        hi, lo = _dd(kind, a, b)
        for i in range(a.size):
            assert Fraction(hi[i]) + Fraction(lo[i]) == op(Fraction(a[i]), Fraction(b[i]))
            assert hi[i] == op(a[i], b[i])  # the high part is the rounded result


def test_log_dd_is_within_2_to_the_minus_56_of_the_decimal_logarithm(rng):
    x = np.concatenate([np.exp(rng.uniform(-700.0, 700.0, 1500)), rng.uniform(0.7, 1.42, 1500),
                        [np.finfo(float).tiny, np.finfo(float).max, 2.0, 0.5, np.sqrt(2.0), np.nextafter(1.0, 2.0)]])
    hi, lo = _dd(2, x)
    with localcontext() as ctx:
        ctx.prec = 40
        for i in range(x.size):
            exact = Decimal(float(x[i])).ln()
            assert abs(Decimal(float(hi[i])) + Decimal(float(lo[i])) - exact) <= abs(exact) * Decimal(2) ** -56
            assert abs(lo[i]) <= 0.5 * np.spacing(abs(hi[i]))  # normalised: hi is ln x rounded, or next to it
    assert tuple(_dd(2, np.array([1.0]))) == (0.0, 0.0)


def test_reduction_by_half_pi_leaves_its_tail_to_2_to_the_minus_64(rng):
    """``n pi/2 + y0 + y1`` equals ``x`` to 2^-64 relative of ``y0`` (pi from a 50-digit literal): far below an ulp."""
    pi = Decimal("3.14159265358979323846264338327950288419716939937510")

    @jit
    def reduce(x, n, y0, y1):
        for i in range(x.size):
            n[i], y0[i], y1[i] = fastmath_trig.rem_pio2(x[i])

    x = np.concatenate([rng.uniform(-1e6, 1e6, 1000), rng.uniform(-7.0, 7.0, 1000), np.pi / 2 * np.arange(-8, 9)])
    n, y0, y1 = np.empty(x.size, np.int64), np.empty_like(x), np.empty_like(x)
    reduce(x, n, y0, y1)
    assert np.all(np.abs(y0) <= 0.7854)
    with localcontext() as ctx:
        ctx.prec = 50
        for i in range(x.size):
            rest = Decimal(float(x[i])) - int(n[i]) * pi / 2
            assert abs(Decimal(float(y0[i])) + Decimal(float(y1[i])) - rest) <= abs(rest) * Decimal(2) ** -64


def test_the_portable_functions_use_no_fused_multiply_add():
    """With fastmath off LLVM keeps every product rounded: no FMA instruction even when the CPU has one
    (an FMA would give other bits than a CPU without it)."""
    def loop(x, out):
        for i in range(x.size):
            out[i] = (fastmath.power(x[i], 0.41) + fastmath.log10(x[i]) + fastmath_trig.sin(x[i])
                      + fastmath_trig.arctan2(x[i], 1.5) + fastmath_trig.arcsin(0.5 * x[i]) + fastmath.cbrt(x[i])
                      + fastmath.exp10(x[i]) + fastmath_trig.cos(x[i]) + fastmath.exp(x[i]) + fastmath.pow_pos(x[i], 0.3))

    compiled = numba.njit(error_model="numpy")(loop)  # the kernels' options, no cache: cached code has no asm
    compiled(np.linspace(0.1, 1.0, 8), np.empty(8))
    asm = compiled.inspect_asm(compiled.signatures[0]).lower()
    assert "mulsd" in asm or "mulpd" in asm or "fmul" in asm  # the code was found
    assert "fmadd" not in asm and "fmsub" not in asm and "fnmadd" not in asm and "fnmsub" not in asm
    assert not any(f"@{name}" in asm or f"call\t{name}" in asm
                   for name in ("log", "exp", "pow", "sin", "cos", "atan2", "asin", "cbrt", "log10"))
