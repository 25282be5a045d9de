"""Bit casts between float64 and int64 for the arithmetic functions (:mod:`ctem._kernels.fastmath`,
:mod:`ctem._kernels.fastmath_trig`): the IEEE-754 bits, read and written without conversion;
and an atomic fetch-and-add for the parallel loops (:func:`fetch_add`): LLVM instructions that
numba does not expose.
"""

from llvmlite import ir
from numba import types
from numba.core import cgutils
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


@intrinsic
def fetch_add(typingctx, counter, index, value):
    """Atomically add `value` to ``counter[index]`` (an int64 array) and return the value it had
    (LLVM ``atomicrmw add``, sequentially consistent): threads of one parallel loop take work
    items from a shared counter, each item exactly once."""
    if not (isinstance(counter, types.Array) and counter.dtype == types.int64):
        return None
    sig = types.int64(counter, types.intp, types.int64)

    def codegen(context, builder, signature, args):
        arr, idx, val = args
        ary = context.make_array(signature.args[0])(context, builder, arr)
        ptr = cgutils.get_item_pointer(context, builder, signature.args[0], ary, [idx])
        return builder.atomic_rmw("add", ptr, val, "seq_cst")

    return sig, codegen
