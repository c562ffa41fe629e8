"""Standard normal draws from a numpy Generator, bit for bit numpy's, compiled.

:func:`standard_normal_into` (N,) = ``rng.standard_normal(out=out)``: the same numbers, and the
generator is left in the same state. It runs numba's port of numpy's ziggurat
(``numba/np/random/distributions.py``, the tables of numpy's ``ziggurat_constants.h``) on the
generator's own bit generator, about 3 ns a number here against numpy's 10.

Why not pass the Generator to a jitted function: numba's unboxing of a Generator (three
``ctypes.cast`` calls) costs 7 µs a call with warm caches and 30 µs in a simulation step, as
much as the draws themselves at N = 10⁴. Here the Generator value is built inside the compiled
code from the bit generator's state address and its three ``next_*`` function pointers (the
C functions of the bit generator's type, looked up once per type and process; the state
address is read from the live object at every call, so nothing stale survives a copy or a
pickle). The intrinsic fills numba's own data model of ``NumPyRandomGeneratorType``
(``numba/np/random/generator_core.py``, numba pinned in requirements.txt); a numba whose model
differs fails the bit-for-bit tests in tests/test_inertial_spin.py.

Not thread-safe (numpy's methods take the bit generator's lock, this does not): a Generator is
drawn from by one thread at a time.
"""
from __future__ import annotations

import ctypes

import numpy as np
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["standard_normal_into"]

_GENERATOR = types.NumPyRandomGeneratorType("NumPyRandomGeneratorType")
_BIT_GENERATOR = types.NumPyRandomBitGeneratorType("bit_generator")
_NEXT = ("next_uint64", "next_uint32", "next_double")
_FUNCTIONS: dict[type, tuple[int, int, int]] = {}   # bit generator type -> next_* addresses


@intrinsic
def _generator(typingctx, state, next_uint64, next_uint32, next_double):
    """A numba Generator on the bit generator state at address ``state`` (no Python object
    behind it: the caller keeps the bit generator alive)."""
    sig = _GENERATOR(types.uintp, types.uintp, types.uintp, types.uintp)

    def codegen(context, builder, signature, args):
        bit = cgutils.create_struct_proxy(_BIT_GENERATOR)(context, builder)
        bit.parent = cgutils.get_null_value(bit.parent.type)
        bit.state_address = args[0]
        bit.state = args[0]
        bit.fnptr_next_uint64 = args[1]
        bit.fnptr_next_uint32 = args[2]
        bit.fnptr_next_double = args[3]
        bit.bit_generator = context.get_constant(types.uintp, 0)
        gen = cgutils.create_struct_proxy(_GENERATOR)(context, builder)
        gen.bit_generator = bit._getvalue()
        gen.meminfo = cgutils.get_null_value(gen.meminfo.type)
        gen.parent = cgutils.get_null_value(gen.parent.type)
        return gen._getvalue()

    return sig, codegen


@njit(cache=True)
def _fill(state, next_uint64, next_uint32, next_double, out):
    rng = _generator(state, next_uint64, next_uint32, next_double)
    for i in range(out.shape[0]):
        out[i] = rng.standard_normal()
    return out


def standard_normal_into(rng: np.random.Generator, out: np.ndarray) -> np.ndarray:
    """Fill ``out`` (N,) float64, C-contiguous, with ``rng.standard_normal(out=out)``'s numbers
    (and advance ``rng`` as that does); returns ``out``."""
    bit = rng.bit_generator
    interface = bit.ctypes
    functions = _FUNCTIONS.get(type(bit))
    if functions is None:
        functions = tuple(ctypes.cast(getattr(interface, name), ctypes.c_void_p).value
                          for name in _NEXT)
        _FUNCTIONS[type(bit)] = functions
    return _fill(interface.state_address, *functions, out)
