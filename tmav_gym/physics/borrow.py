"""Borrowed array views for the compiled step: the same arrays without reference counting.

Why: numba counts references to every array a compiled function receives or takes from a tuple,
with an atomic add at its entry and an atomic subtract at its exit (``NRT_incref``/``NRT_decref``).
A physics step calls a dozen kernels with ten to twenty arrays each, so at a block of one lane (the
single env) these atomics were about a fifth of the step's time, and a tenth at a block of 32.
A view whose memory-info pointer is null is skipped by both (a branch, not an atomic).

A borrowed view owns nothing: it is valid while the array it was made from is alive. numba frees
an array after the last statement that uses its variable, so the owners are kept in a tuple that
``keep_alive`` uses after the last use of the views; the views are passed down, never returned or
stored (``sim._advance_lanes``). The arithmetic is untouched: the same bits.
"""

from numba import types
from numba.core import cgutils
from numba.extending import intrinsic
from numba.np.arrayobj import make_array


def _borrow_value(context, builder, ty, value):
    if isinstance(ty, types.Array):
        src = make_array(ty)(context, builder, value=value)
        out = make_array(ty)(context, builder, value=value)
        out.meminfo = cgutils.get_null_value(src.meminfo.type)
        out.parent = cgutils.get_null_value(src.parent.type)
        return out._getvalue()
    if isinstance(ty, types.BaseTuple):
        for k, member in enumerate(ty):
            item = builder.extract_value(value, k)
            value = builder.insert_value(value, _borrow_value(context, builder, member, item), k)
        return value
    return value


@intrinsic
def borrowed(typingctx, x):
    """``x`` (an array, or a tuple or namedtuple of arrays and other values) with every array a
    borrowed view of it: the same data, shape and strides, no reference counting."""

    def codegen(context, builder, signature, args):
        return _borrow_value(context, builder, signature.args[0], args[0])

    return x(x), codegen


@intrinsic
def keep_alive(typingctx, x):
    """Uses ``x`` here and emits nothing: its arrays are not freed before this statement."""

    def codegen(context, builder, signature, args):
        return context.get_dummy_value()

    return types.none(x), codegen
