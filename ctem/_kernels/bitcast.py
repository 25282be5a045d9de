"""Bit casts between float64 and int64 for the arithmetic functions (:mod:`ctem._kernels.fastmath`,
:mod:`ctem._kernels.fastmath_trig`): the IEEE-754 bits, read and written without conversion.
"""

from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from ctem._numba import jit


@intrinsic
def float_bits(typingctx, x):
    """The IEEE-754 bits of a float64 as an int64 (a bit cast, no conversion)."""
    sig = types.int64(types.float64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return sig, codegen


@intrinsic
def bits_float(typingctx, b):
    """The float64 whose IEEE-754 bits are the int64 `b` (a bit cast, no conversion)."""
    sig = types.float64(types.int64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return sig, codegen


@jit(inline="always")
def exponent_bits(x):
    """The 11 biased exponent bits of a float64."""
    return (float_bits(x) >> 52) & 0x7FF
