"""Compile-time SIMD and memory hints for the compiled parts (numba + LLVM).

On CPUs with AVX-512 LLVM's loop vectorizer still prefers 256-bit vectors (the tuning of
Skylake-SP and later: wide vectors used to lower the clock). The update loops of the dynamics —
sin/cos, a square root and a division per particle, branch-free — are arithmetic, and 512-bit
vectors halve their instructions. Measured on this project's machine (N = 10⁴, in the caches):
the fused Vicsek rotation + update (``rotate_update``) 3.7 instead of 7.1 ns per particle, the
inertial spin update 5.5 instead of 8.0. Loops that mostly move data (the cell sort, the
gather, the out-of-order draws) were no faster or a little slower, so the hint is given per
function, not for the whole process.

The vector width changes no number: each lane performs the same IEEE-754 operations in the same
order (numba compiles without fast-math, so nothing is contracted or reassociated), and the
tests compare trajectories and bags bit for bit.

:func:`prefetch_row` / :func:`prefetch_row_for_write` ask the CPU to bring the cache line of one
row of an array in ahead of its use (``llvm.prefetch``): a hint, which changes no number either.
"""
from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.core.errors import TypingError
from numba.extending import intrinsic

__all__ = ["prefer_wide_vectors", "compiled_copy", "prefetch_row", "prefetch_row_for_write"]

#: the LLVM function attribute set by :func:`prefer_wide_vectors`
WIDE_VECTORS = '"prefer-vector-width"="512"'


@intrinsic
def prefer_wide_vectors(typingctx):
    """Called at the top of an ``@njit`` function: LLVM may vectorize its loops with 512-bit
    vectors (function attribute ``prefer-vector-width=512``; without AVX-512 the widest legal
    vectors are used). Generates no code."""
    sig = types.void()

    def codegen(context, builder, signature, args):
        # llvmlite's FunctionAttributes only admits the attributes it knows by name; a string
        # attribute is printed as given (its items are emitted in sorted order)
        set.add(builder.function.attributes, WIDE_VECTORS)
        return context.get_dummy_value()

    return sig, codegen


def compiled_copy(dispatcher, wide: bool = True):
    """A fresh, uncached compilation of the ``@njit`` function ``dispatcher`` (same options);
    with ``wide=False`` its calls to :func:`prefer_wide_vectors` generate nothing: the function
    without the hint. For the tests (the same bits, the attribute in the IR) and
    benchmarks/bench_wide_vectors.py (the speed-up)."""
    import types as pytypes

    from numba import njit

    f = dispatcher.py_func
    glob = dict(f.__globals__, prefer_wide_vectors=prefer_wide_vectors if wide else _no_hint)
    copy = pytypes.FunctionType(f.__code__, glob, f.__name__, f.__defaults__, f.__closure__)
    options = {k: v for k, v in dispatcher.targetoptions.items()
               if k not in ("cache", "nopython")}
    return njit(**options)(copy)


@intrinsic
def _no_hint(typingctx):
    return types.void(), lambda context, builder, signature, args: context.get_dummy_value()


def _prefetch(write: int):
    @intrinsic
    def prefetch(typingctx, arr, index):
        if not (isinstance(arr, types.Array) and arr.ndim == 2 and arr.layout == "C"):
            raise TypingError(f"prefetch needs a C-contiguous 2-D array, got {arr}")
        sig = types.void(arr, types.intp)

        def codegen(context, builder, signature, args):
            ary = context.make_array(signature.args[0])(context, builder, args[0])
            cols = builder.extract_value(ary.shape, 1)
            ptr = builder.gep(ary.data, [builder.mul(args[1], cols)])
            i8p, i32 = ir.IntType(8).as_pointer(), ir.IntType(32)
            fn = cgutils.get_or_insert_function(
                builder.module, ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32]),
                "llvm.prefetch.p0")
            # (address, 0 read / 1 write, locality 3: keep in all cache levels, data cache)
            builder.call(fn, [builder.bitcast(ptr, i8p), ir.Constant(i32, write),
                              ir.Constant(i32, 3), ir.Constant(i32, 1)])
            return context.get_dummy_value()

        return sig, codegen

    return prefetch


#: prefetch_row(arr, i): the cache line of row i of a C-contiguous 2-D array, to be read
#: (no bounds check: i must be a row of arr)
prefetch_row = _prefetch(0)
#: prefetch_row_for_write(arr, i): the same, to be written
prefetch_row_for_write = _prefetch(1)
