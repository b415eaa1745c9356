"""A prefetch hint for the compiled loop: ask for the cache line of an array's row before it is read.

Why: in the unmasked worlds the learners' tables outgrow the processor's caches, and each step reads a row
found through the state index (two misses, one after the other: the index's slot, then the row). The next
state is known, but for a change of progress, as soon as the actions are chosen (moves are deterministic), so
the loop looks its row up then and asks for the row's line (`loop._prefetch_rows`), and both misses overlap the
step's own work. Where the keys' rows are a dense array (`loop._dense_rows`), its entries for every move an
agent may make next are prefetched a step earlier (`loop._prefetch_next`), so that even the first of the two
reads hits. A hint changes no value: a wrong guess costs a line of cache, nothing else.
"""

from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic


def _emit(builder, ptr):
    """The call of llvm.prefetch (read, high locality, data) on the line at `ptr`, as a byte pointer: the function
    is declared once per module, whatever the arrays' element types."""
    i8p, i32 = ir.IntType(8).as_pointer(), ir.IntType(32)
    fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32]),
                                        "llvm.prefetch.p0")
    builder.call(fn, [builder.bitcast(ptr, i8p), i32(0), i32(3), i32(1)])


@intrinsic
def prefetch(typingctx, arr, i, j):
    """Prefetch (for reading, into every cache level) the line holding arr[i, j] of a 2-D array (in range)."""
    if not isinstance(arr, types.Array) or arr.ndim != 2:
        return None

    def codegen(context, builder, sig, args):
        aryty = sig.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        idx = [context.cast(builder, args[k], sig.args[k], types.intp) for k in (1, 2)]
        ptr = cgutils.get_item_pointer2(context, builder, ary.data, cgutils.unpack_tuple(builder, ary.shape),
                                        cgutils.unpack_tuple(builder, ary.strides), aryty.layout, idx)
        _emit(builder, ptr)
        return context.get_dummy_value()

    return types.void(arr, i, j), codegen


@intrinsic
def prefetch1(typingctx, arr, i):
    """Prefetch the line holding arr[i] of a 1-D array (in range), as `prefetch`."""
    if not isinstance(arr, types.Array) or arr.ndim != 1:
        return None

    def codegen(context, builder, sig, args):
        aryty = sig.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        idx = [context.cast(builder, args[1], sig.args[1], types.intp)]
        ptr = cgutils.get_item_pointer2(context, builder, ary.data, cgutils.unpack_tuple(builder, ary.shape),
                                        cgutils.unpack_tuple(builder, ary.strides), aryty.layout, idx)
        _emit(builder, ptr)
        return context.get_dummy_value()

    return types.void(arr, i), codegen
