"""The arithmetic logarithm, exponential and power of :mod:`ctem._kernels.fastmath`.

They replace the C library inside pixel loops, so they must give the library's values to
a few ulp over their whole stated domain, and the loops that use them must vectorise.
"""

import re

import numba
import numpy as np
import pytest

from ctem._numba import jit
from ctem._kernels import fastmath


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
