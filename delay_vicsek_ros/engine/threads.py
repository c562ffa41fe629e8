"""A team of threads for one flock: plain Python threads calling ``nogil`` numba kernels, met
at a blocking barrier inside the compiled code.

Why not numba's ``parallel=True``: its OpenMP and TBB layers start a pool when such a function
is loaded and keep its threads spinning between parallel regions, which slows every other
process on a small machine; its ``workqueue`` layer does not spin but aborts the process when
two Python threads launch parallel regions at once (an executor, Dask threads), and none of
them lets the kernel choose the partition. Here a :class:`Team` of k threads (the caller is
member 0, k − 1 workers wait on a ``threading`` lock: no CPU while idle) runs one compiled
function per call, each member on its own share of the work, and the members meet between the
phases of a step at a barrier in the compiled code (:func:`barrier_wait`: atomic counters,
a short poll, then a Linux futex wait, which takes no CPU; libc's ``syscall`` is called
through its address, an argument, so that the kernels stay in numba's on-disk cache). A
process that never asks for threads > 1 starts no thread.

The partition of a step (:mod:`.threaded`) is by the counting sort's cell columns, so that the
result of every particle is computed by exactly the instructions the one-thread kernel uses:
the trajectories are bit for bit the same for every k.
"""
from __future__ import annotations

import ctypes
import platform
import threading
import weakref

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["Team", "barrier_wait", "MAX_THREADS", "check_threads"]

#: the most threads a run may ask for (the schema's limit)
MAX_THREADS = 256

_libc = ctypes.CDLL(None, use_errno=True)
#: address of libc's ``syscall`` (the barrier's futex calls; passed to the kernels)
SYSCALL_ADDRESS = ctypes.cast(_libc.syscall, ctypes.c_void_p).value
#: the futex system call's number on this machine (Linux)
SYS_FUTEX = {"x86_64": 202, "aarch64": 98}.get(platform.machine(), 0)
_FUTEX_WAIT, _FUTEX_WAKE = 128, 129          # FUTEX_WAIT_PRIVATE, FUTEX_WAKE_PRIVATE
#: polls of the barrier before a member goes to sleep on it (≈ 5-15 µs): the other members
#: are usually a few µs away, and waking a sleeping thread costs more than that
SPINS = 500
_X86 = platform.machine() in ("x86_64", "AMD64", "i686")


def check_threads(threads) -> int:
    """``threads`` as an int in [1, MAX_THREADS] (ValueError naming the range otherwise)."""
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) \
            or not 1 <= threads <= MAX_THREADS:
        raise ValueError(f"threads must be an integer in [1, {MAX_THREADS}], got {threads!r}")
    return int(threads)


def _i32_ptr(builder, address):
    return builder.inttoptr(address, ir.IntType(32).as_pointer())


@intrinsic
def _fetch_add(typingctx, address, value):
    """Atomically add ``value`` to the int32 at ``address``; the old value (seq_cst)."""
    sig = types.int32(types.uintp, types.int32)

    def codegen(context, builder, signature, args):
        return builder.atomic_rmw("add", _i32_ptr(builder, args[0]), args[1], "seq_cst")

    return sig, codegen


@intrinsic
def _load(typingctx, address):
    """The int32 at ``address`` (an atomic seq_cst load)."""
    sig = types.int32(types.uintp)

    def codegen(context, builder, signature, args):
        return builder.load_atomic(_i32_ptr(builder, args[0]), "seq_cst", 4)

    return sig, codegen


@intrinsic
def _store(typingctx, address, value):
    """Store the int32 ``value`` at ``address`` (atomic, seq_cst)."""
    sig = types.void(types.uintp, types.int32)

    def codegen(context, builder, signature, args):
        builder.store_atomic(args[1], _i32_ptr(builder, args[0]), "seq_cst", 4)
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _pause(typingctx):
    """A spin-wait hint (x86 ``pause``; nothing elsewhere)."""
    sig = types.void()

    def codegen(context, builder, signature, args):
        if _X86:
            fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(
                ir.VoidType(), []), "llvm.x86.sse2.pause")
            builder.call(fn, [])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _futex(typingctx, syscall, number, address, op, value):
    """``syscall(number, address, op, value, NULL, NULL, 0)`` through libc's ``syscall`` at
    address ``syscall`` (the futex call: wait while *address == value, or wake value
    sleepers)."""
    sig = types.int64(types.uintp, types.int64, types.uintp, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        fty = ir.FunctionType(i64, [i64] * 7)
        f = builder.inttoptr(args[0], fty.as_pointer())
        zero = ir.Constant(i64, 0)
        return builder.call(f, [args[1], args[2], args[3], args[4], zero, zero, zero])

    return sig, codegen


@njit(cache=True, inline="always")
def barrier_wait(sync):
    """Wait until every member of the team has called it (``sync`` = :attr:`Team.sync`). A
    counting barrier with a generation number: the last member to arrive resets the count,
    advances the generation and wakes the sleepers; the others poll the generation SPINS
    times, then sleep on it (a futex: no CPU). One member alone returns at once."""
    k = np.int32(sync[2])
    if k <= 1:
        return
    count = sync[0]
    generation = count + np.uintp(4)
    sleepers = count + np.uintp(8)
    gen = _load(generation)
    if _fetch_add(count, np.int32(1)) == k - 1:
        _store(count, np.int32(0))
        _fetch_add(generation, np.int32(1))
        if _load(sleepers) > 0:
            _futex(sync[1], np.int64(sync[4]), generation, np.int64(_FUTEX_WAKE),
                   np.int64(1 << 30))
        return
    for _ in range(np.int64(sync[3])):
        if _load(generation) != gen:
            return
        _pause()
    _fetch_add(sleepers, np.int32(1))
    while _load(generation) == gen:
        _futex(sync[1], np.int64(sync[4]), generation, np.int64(_FUTEX_WAIT), np.int64(gen))
    _fetch_add(sleepers, np.int32(-1))


class Team:
    """k threads for the kernels of :mod:`.threaded`: :meth:`run` calls ``fn(*args, member)`` on
    every member (the caller is member 0) and returns member 0's result once all are done.

    ``sync`` (5,) uintp: (barrier address, libc ``syscall``'s address, k, SPINS, SYS_FUTEX),
    the compiled kernels' handle on the barrier. The workers are daemon threads that sleep on a lock between calls
    and end when the team is closed or garbage-collected.
    """

    def __init__(self, threads: int):
        self.size = check_threads(threads)
        if self.size > 1 and not SYS_FUTEX:
            raise OSError(f"threads > 1 need Linux futexes (x86_64 or aarch64), this is "
                          f"{platform.machine()}")
        # count, generation, sleepers (int32 each), on a cache line of their own
        self._barrier = np.zeros(16, np.int32)
        self.sync = np.array([self._barrier.ctypes.data, SYSCALL_ADDRESS, self.size, SPINS,
                              SYS_FUTEX], np.uintp)
        self._jobs: list[tuple | None] = [None] * self.size
        self._go = [threading.Semaphore(0) for _ in range(self.size)]
        self._done = threading.Semaphore(0)
        self._errors: list[BaseException] = []
        self._workers = [threading.Thread(target=_serve, args=(weakref.ref(self), m, self._go[m]),
                                          name=f"delay-vicsek-{m}", daemon=True)
                         for m in range(1, self.size)]
        for w in self._workers:
            w.start()
        self._closer = weakref.finalize(self, _close, self._go[1:], self._workers)

    def run(self, fn, *args):
        """``fn(*args, m)`` on members m = 0 .. k−1 at once; member 0's return value."""
        if self.size == 1:
            return fn(*args, 0)
        self._errors.clear()
        for m in range(1, self.size):
            self._jobs[m] = (fn, args)
            self._go[m].release()
        try:
            out = fn(*args, 0)
        finally:
            for _ in range(1, self.size):
                self._done.acquire()
            for m in range(1, self.size):
                self._jobs[m] = None
        if self._errors:
            raise self._errors[0]
        return out

    def close(self) -> None:
        self._closer()


def _serve(team_ref, member: int, go: threading.Semaphore) -> None:
    while True:
        go.acquire()
        team = team_ref()
        if team is None or team._jobs[member] is None:
            return
        fn, args = team._jobs[member]
        try:
            fn(*args, member)
        except BaseException as exc:   # re-raised by Team.run in the caller
            team._errors.append(exc)
        finally:
            done = team._done
            del team, fn, args
            done.release()


def _close(gos, workers) -> None:
    for go in gos:
        go.release()               # a worker finding no job ends
    for w in workers:
        if w is not threading.current_thread():
            w.join(timeout=1.0)
