"""numpy's PCG64 draws out of order: the k-th ``Generator.random()`` double of a step, for any k,
without drawing the k − 1 before it (numba + LLVM i128).

The cell-order storage of large flocks (:mod:`.cell_order`) keeps particle ``order[q]`` in row q,
while the noise stream is drawn in the public order: particle i gets the i-th draw of the step.
Drawing the step's N numbers and then reading them at ``order[q]`` costs a random read per
particle (≈ 5 ns at N = 10⁶: the draws outgrow the caches). PCG64 is a 128-bit linear
congruential generator with an output permutation (O'Neill 2014; numpy's ``pcg64.h``):

    s_{k+1} = M s_k + inc  (mod 2¹²⁸),     out_k = rotr64(hi(s_k) ^ lo(s_k), s_k >> 122),
    Generator.random() = (out >> 11) · 2⁻⁵³,

so the state after k draws from s is s_k = A_k s + C_k with A_k = M^k and
C_k = inc (M^{k−1} + … + M + 1). Writing k = h·B + l (B = 1024),
s_k = A_l (A_{hB} s + C_{hB}) + C_l: with the N/B block states of a step computed first, the
draw of particle ``order[q]`` is one 128-bit multiply-add (from two small tables that stay in
the caches) and the output function: the same numbers, bit for bit, as drawing them, for
≈ 2.4 ns a number and 4 bytes read (``order``) instead of a random read of 8.
"""
from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

__all__ = ["MULTIPLIER", "BLOCK_BITS", "BLOCK", "JumpTables", "state_of", "set_state",
           "state_words", "set_state_words", "draws", "draws_rows", "advance_state"]

#: PCG64's multiplier (PCG_DEFAULT_MULTIPLIER_128 of numpy's pcg64.h)
MULTIPLIER = 0x2360ED051FC65DA44385DF649FCCF645
_MASK64 = (1 << 64) - 1


def _wide(builder, lo, hi):
    i128 = ir.IntType(128)
    return builder.or_(builder.zext(lo, i128),
                       builder.shl(builder.zext(hi, i128), ir.Constant(i128, 64)))


def _halves(builder, s):
    i64, i128 = ir.IntType(64), ir.IntType(128)
    return builder.trunc(s, i64), builder.trunc(builder.lshr(s, ir.Constant(i128, 64)), i64)


@intrinsic
def _mul_add(typingctx, a_lo, a_hi, b_lo, b_hi, c_lo, c_hi):
    """(a · b + c) mod 2¹²⁸ as (lo, hi) uint64 halves."""
    u8 = types.uint64
    sig = types.UniTuple(u8, 2)(u8, u8, u8, u8, u8, u8)

    def codegen(context, builder, signature, args):
        a, b, c = (_wide(builder, args[k], args[k + 1]) for k in (0, 2, 4))
        lo, hi = _halves(builder, builder.add(builder.mul(a, b), c))
        return context.make_tuple(builder, signature.return_type, [lo, hi])

    return sig, codegen


@intrinsic
def _draw(typingctx, a_lo, a_hi, c_lo, c_hi, b_lo, b_hi):
    """The double ``Generator.random()`` returns in state s = a · b + c (after that draw)."""
    u8 = types.uint64
    sig = types.float64(u8, u8, u8, u8, u8, u8)

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        a, c, b = (_wide(builder, args[k], args[k + 1]) for k in (0, 2, 4))
        lo, hi = _halves(builder, builder.add(builder.mul(a, b), c))
        x = builder.xor(hi, lo)
        r = builder.lshr(hi, ir.Constant(i64, 58))
        back = builder.and_(builder.sub(ir.Constant(i64, 64), r), ir.Constant(i64, 63))
        out = builder.or_(builder.lshr(x, r), builder.shl(x, back))     # rotate right by r
        mant = builder.lshr(out, ir.Constant(i64, 11))
        return builder.fmul(builder.uitofp(mant, ir.DoubleType()),
                            ir.Constant(ir.DoubleType(), 1.0 / 9007199254740992.0))

    return sig, codegen


def state_of(rng: np.random.Generator) -> tuple[int, int]:
    """(state, inc) of a PCG64 Generator, as Python ints (TypeError for another generator)."""
    bg = rng.bit_generator
    if type(bg) is not np.random.PCG64:
        raise TypeError(f"out-of-order draws need numpy's PCG64, got {type(bg).__name__}")
    st = bg.state["state"]
    return int(st["state"]), int(st["inc"])


def set_state(rng: np.random.Generator, state: int) -> None:
    """Move a PCG64 Generator to ``state`` (128-bit int), keeping its inc and buffered uint32:
    what drawing doubles up to there would leave."""
    full = rng.bit_generator.state
    full["state"]["state"] = int(state)
    rng.bit_generator.state = full


def state_words(rng: np.random.Generator) -> np.ndarray:
    """The 128-bit state of a PCG64 Generator as (2,) uint64, low word first: what the compiled
    kernels advance in place (read back with :func:`set_state_words`)."""
    state = state_of(rng)[0]
    return np.array([state & 0xFFFFFFFFFFFFFFFF, state >> 64], np.uint64)


def set_state_words(rng: np.random.Generator, words: np.ndarray) -> None:
    """Move a PCG64 Generator to the state ``words`` (low, high) of :func:`state_words`."""
    set_state(rng, int(words[1]) << 64 | int(words[0]))


#: log2 of the draws per block of the two-level jump tables
BLOCK_BITS = 10
#: draws per block (the low table: 1024 rows, 32 KB)
BLOCK = 1 << BLOCK_BITS


@njit(cache=True)
def _fill(a_lo, a_hi, c_lo, c_hi, table):
    """Row k = (A, C) of k jumps (a, c): s -> a s + c applied after s -> A s + C gives
    (a A, a C + c); row 0 is the identity (1, 0)."""
    r_alo, r_ahi, r_clo, r_chi = np.uint64(1), np.uint64(0), np.uint64(0), np.uint64(0)
    zero = np.uint64(0)
    for k in range(table.shape[0]):
        table[k, 0] = r_alo
        table[k, 1] = r_ahi
        table[k, 2] = r_clo
        table[k, 3] = r_chi
        r_alo, r_ahi = _mul_add(a_lo, a_hi, r_alo, r_ahi, zero, zero)
        r_clo, r_chi = _mul_add(a_lo, a_hi, r_clo, r_chi, c_lo, c_hi)


def _jump(k: int, inc: int) -> tuple[int, int]:
    """(A_k, C_k) as Python ints: s_k = A_k s_0 + C_k (mod 2¹²⁸)."""
    a, c, ma, mc = 1, 0, MULTIPLIER, inc      # (ma, mc): the jump of 2^bit draws
    m = (1 << 128) - 1
    while k:
        if k & 1:
            a, c = (ma * a) & m, (ma * c + mc) & m
        ma, mc = (ma * ma) & m, (ma * mc + mc) & m
        k >>= 1
    return a, c


def _halves_of(*values: int) -> np.ndarray:
    return np.array([[v & _MASK64, v >> 64] for v in values], np.uint64)


class JumpTables:
    """The jumps of a PCG64 stream with increment ``inc`` for the draws 1 … n of a step:
    ``low[l]`` = (A_l, C_l) for l < BLOCK, ``high[h]`` = (A_{h·BLOCK}, C_{h·BLOCK}), and
    ``step`` = (A_n, C_n); rows are (lo A, hi A, lo C, hi C) uint64. 32 bytes per BLOCK draws:
    both tables stay in the caches, whatever the storage order."""

    def __init__(self, n: int, inc: int):
        self.n, self.inc = int(n), int(inc)
        self.low = self._table(1, BLOCK)
        self.high = self._table(BLOCK, self.n // BLOCK + 1)
        self.step = _halves_of(*_jump(self.n, self.inc)).reshape(4)
        self.bases = np.empty((len(self.high), 2), np.uint64)    # scratch of draws()

    def copy(self) -> "JumpTables":
        """The same (read-only) tables with scratch ``bases`` of its own."""
        new = object.__new__(JumpTables)
        new.__dict__.update(self.__dict__, bases=np.empty_like(self.bases))
        return new

    def _table(self, step: int, rows: int) -> np.ndarray:
        table = np.empty((rows, 4), np.uint64)
        _fill(*(np.uint64(v) for v in _halves_of(*_jump(step, self.inc)).reshape(4)), table)
        return table


@njit(cache=True, inline="always")
def advance_state(s_lo, s_hi, a_lo, a_hi, c_lo, c_hi):
    """(lo, hi) of A s + C: the state after the draws (A, C) stand for."""
    return _mul_add(a_lo, a_hi, s_lo, s_hi, c_lo, c_hi)


@njit(cache=True)
def draws(order, low, high, bases, s_lo, s_hi, out):
    """out[q] = draw number order[q] (0-based) of the generator in state s, i.e. the double the
    (order[q] + 1)-th ``random()`` from s returns: state A_l (A_{hB} s + C_{hB}) + C_l with
    order[q] + 1 = h·B + l. The block states A_{hB} s + C_{hB} first (``bases``), then one
    128-bit multiply-add per number; ``order`` is read in sequence, the tables from the caches."""
    for h in range(high.shape[0]):
        bases[h, 0], bases[h, 1] = _mul_add(high[h, 0], high[h, 1], s_lo, s_hi,
                                            high[h, 2], high[h, 3])
    for q in range(out.shape[0]):
        j = order[q] + 1
        h = j >> BLOCK_BITS
        l = j & (BLOCK - 1)
        out[q] = _draw(low[l, 0], low[l, 1], low[l, 2], low[l, 3], bases[h, 0], bases[h, 1])


@njit(cache=True)
def draws_rows(order, lo, hi, low, high, bases, s_lo, s_hi, out):
    """:func:`draws` for the rows q = lo .. hi−1 only (one thread's share of a step: every
    number is the same whoever computes it): out[q] = draw number order[q], or draw number q
    if ``order`` is empty (the public order). ``bases`` (as long as ``high``) is this caller's
    scratch; only the blocks the rows need are computed."""
    if hi <= lo:
        return
    ids = order.shape[0] == 0
    h0, h1 = 0, high.shape[0]
    if ids:
        h0, h1 = (lo + 1) >> BLOCK_BITS, (hi >> BLOCK_BITS) + 1
    for h in range(h0, h1):
        bases[h, 0], bases[h, 1] = _mul_add(high[h, 0], high[h, 1], s_lo, s_hi,
                                            high[h, 2], high[h, 3])
    for q in range(lo, hi):
        j = (q if ids else order[q]) + 1
        h = j >> BLOCK_BITS
        l = j & (BLOCK - 1)
        out[q] = _draw(low[l, 0], low[l, 1], low[l, 2], low[l, 3], bases[h, 0], bases[h, 1])
