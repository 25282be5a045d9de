"""Bit casts between float64 and int64 for the arithmetic functions (:mod:`ctem._kernels.fastmath`,
:mod:`ctem._kernels.fastmath_trig`): the IEEE-754 bits, read and written without conversion;
an atomic fetch-and-add for the parallel loops (:func:`fetch_add`): LLVM instructions that
numba does not expose; and arrays without a reference-counted owner (:func:`borrowed`), which
the batch kernels take of their arguments so that numba counts no references to them.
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


def _without_meminfo(context, builder, ty, value):
    """`value` of numba type `ty` with every array in it (at any tuple depth) stripped of its
    reference-counted owner (its ``meminfo`` and ``parent`` set to null)."""
    if isinstance(ty, types.Array):
        src = context.make_array(ty)(context, builder, value)
        dst = context.make_array(ty)(context, builder)
        for field in ("nitems", "itemsize", "data", "shape", "strides"):
            setattr(dst, field, getattr(src, field))
        dst.meminfo = cgutils.get_null_value(dst.meminfo.type)
        dst.parent = cgutils.get_null_value(dst.parent.type)
        return dst._getvalue()
    if isinstance(ty, types.BaseTuple):
        out = value
        for k, item_ty in enumerate(ty.types):
            item = _without_meminfo(context, builder, item_ty, builder.extract_value(value, k))
            out = builder.insert_value(out, item, k)
        return out
    return value


@intrinsic
def borrowed(typingctx, value):
    """`value` (an array, or a tuple of arrays and scalars, nested) with its arrays borrowed: the
    same data, shape and strides, with no reference-counted owner, so that numba's reference
    counting skips them (each count is an atomic add on the owner, which both threads of a
    parallel loop share). Valid only while the arrays given live: the kernels take it of their
    arguments, which their caller holds for the whole call."""
    sig = value(value)

    def codegen(context, builder, signature, args):
        return _without_meminfo(context, builder, signature.args[0], args[0])

    return sig, codegen
