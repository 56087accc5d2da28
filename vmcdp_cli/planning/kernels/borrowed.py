"""Array views that hold no reference, for the hot loops of the generated kernels.

Every numba array carries a reference-counted owner (its *meminfo*); passing an array to a
compiled helper that numba does not manage to optimise (one with a loop and an early exit, such
as the constraint checks) costs an atomic increment and decrement of that count per array and
per call. In the rollouts of the lookahead (an ID step, a stage cost, a segment check and a
distance per rollout step, about twenty array arguments in all) these atomics took more than
half of each step: about 190 ns of the Example 2 rollout step against about 80 ns without them,
measured on the 2-core Xeon this project is benchmarked on.

:func:`borrowed` returns a view of the same memory (same data pointer, shape and strides) with no
owner, so passing it around costs nothing. The rule that makes this safe: **borrow only the
enclosing function's own parameters**, never a local array. A parameter outlives the call (the
caller holds it), so its view does too; a local array may be freed by numba right after its last
use, which could be before the view's last use. A borrowed view is never returned and never
stored in anything that is returned.
"""

from __future__ import annotations

from numba import types
from numba.core import cgutils
from numba.extending import intrinsic


@intrinsic
def borrowed(typingctx, arr):
    """A view of ``arr`` without an owner (see the module docstring for when it may be used).

    Parameters
    ----------
    arr : ndarray
        A parameter of the calling function.

    Returns
    -------
    ndarray
        Same type, data, shape and strides as ``arr``; its meminfo and parent are null.
    """
    if not isinstance(arr, types.Array):
        return None

    def codegen(context, builder, signature, args):
        source = context.make_array(arr)(context, builder, value=args[0])
        view = context.make_array(arr)(context, builder)
        for field in ("nitems", "itemsize", "data", "shape", "strides"):
            setattr(view, field, getattr(source, field))
        view.meminfo = cgutils.get_null_value(view.meminfo.type)
        view.parent = cgutils.get_null_value(view.parent.type)
        return view._getvalue()

    return arr(arr), codegen
