"""Array views for the compiled step that cost nothing at run time: borrowed (no reference
counting) and flat (no reshape call).

Flat views (``flat_view``, ``rows_view``): a C-contiguous array seen as one row, or with its trailing
axes merged. numba's ``reshape`` calls a C helper every time to check the layout (about 25 calls per
physics step); for a C-contiguous array the answer is known when compiling.

Borrowed views (``borrowed``): numba counts references to every array a compiled function receives
or takes from a tuple, with an atomic add at its entry and an atomic subtract at its exit
(``NRT_incref``/``NRT_decref``). A physics step calls a dozen kernels with ten to twenty arrays each,
and an atomic instruction also waits for the core's pending stores: these took 2 % to 20 % of a
single env's step from one run to the next (perf), and half of the batched readout. A view whose
memory-info pointer is null is skipped by both (a branch, not an atomic).

A borrowed view owns nothing: it is valid while the array it was made from is alive. It is made
from a kernel's own arguments, which its caller holds (``_kernels.step_block``), or from arrays the
kernel made, kept in a tuple that ``keep_alive`` uses after the views' last use (numba frees an
array after the last statement that uses its variable; ``sim._advance_lanes``). Views are passed
down, never returned or stored. The arithmetic is untouched: the same bits.
"""

from numba import types
from numba.core import cgutils
from numba.extending import intrinsic
from numba.np.arrayobj import make_array, populate_array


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


def _merged_view(context, builder, aty, outty, value, n_lead):
    """A view of the C-contiguous array ``value`` keeping its first ``n_lead`` axes and merging the rest."""
    src = make_array(aty)(context, builder, value=value)
    out = make_array(outty)(context, builder)
    shapes = cgutils.unpack_tuple(builder, src.shape, aty.ndim)
    strides = cgutils.unpack_tuple(builder, src.strides, aty.ndim)
    rest = context.get_constant(types.intp, 1)
    for s in shapes[n_lead:]:
        rest = builder.mul(rest, s)
    populate_array(out, data=src.data, shape=list(shapes[:n_lead]) + [rest],
                   strides=list(strides[:n_lead]) + [src.itemsize], itemsize=src.itemsize, meminfo=src.meminfo,
                   parent=src.parent)
    res = out._getvalue()
    context.nrt.incref(builder, outty, res)  # a new reference to the same memory
    return res


@intrinsic
def flat_view(typingctx, a):
    """A C-contiguous array as a 1-D view of all its entries (``a.reshape(a.size)``)."""
    if not isinstance(a, types.Array) or a.layout != "C":
        return None
    outty = a.copy(ndim=1, layout="C")

    def codegen(context, builder, signature, args):
        return _merged_view(context, builder, a, outty, args[0], 0)

    return outty(a), codegen


@intrinsic
def rows_view(typingctx, a):
    """A C-contiguous array of 2 or more axes as a 2-D view: its first axis, then all the others
    merged (``a.reshape(a.shape[0], -1)``)."""
    if not isinstance(a, types.Array) or a.layout != "C" or a.ndim < 2:
        return None
    outty = a.copy(ndim=2, layout="C")

    def codegen(context, builder, signature, args):
        return _merged_view(context, builder, a, outty, args[0], 1)

    return outty(a), codegen
