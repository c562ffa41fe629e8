"""A team of threads for one flock: plain Python threads calling ``nogil`` numba kernels, met
at a blocking barrier inside the compiled code.

Why not numba's ``parallel=True``: its OpenMP and TBB layers start a pool when such a function
is loaded and keep its threads spinning between parallel regions, which slows every other
process on a small machine; its ``workqueue`` layer does not spin but aborts the process when
two Python threads launch parallel regions at once (an executor, Dask threads), and none of
them lets the kernel choose the partition. Here a :class:`Team` of k threads (the caller is
member 0, k − 1 workers wait on a ``threading`` lock: no CPU while idle) runs one compiled
function per call, each member on its own share of the work, and the members meet between the
phases of a step at a POSIX barrier (glibc's ``pthread_barrier_wait``: a futex wait, no
spinning), called from the compiled code through its address (:func:`barrier_wait`; an
argument, so the kernels stay in numba's on-disk cache). A process that never asks for
threads > 1 starts no thread.

The partition of a step (:mod:`.threaded`) is by the counting sort's cell columns, so that the
result of every particle is computed by exactly the instructions the one-thread kernel uses:
the trajectories are bit for bit the same for every k.
"""
from __future__ import annotations

import ctypes
import threading
import weakref

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

__all__ = ["Team", "barrier_wait", "MAX_THREADS", "check_threads"]

#: the most threads a run may ask for (the schema's limit)
MAX_THREADS = 256

_libc = ctypes.CDLL(None, use_errno=True)
_init = _libc.pthread_barrier_init
_init.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_uint]
_init.restype = ctypes.c_int
_destroy = _libc.pthread_barrier_destroy
_destroy.argtypes = [ctypes.c_void_p]
_destroy.restype = ctypes.c_int
#: address of pthread_barrier_wait (passed to the kernels)
WAIT_ADDRESS = ctypes.cast(_libc.pthread_barrier_wait, ctypes.c_void_p).value
#: bytes reserved for a pthread_barrier_t (32 on x86-64 and aarch64 glibc)
_BARRIER_BYTES = 128


def check_threads(threads) -> int:
    """``threads`` as an int in [1, MAX_THREADS] (ValueError naming the range otherwise)."""
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) \
            or not 1 <= threads <= MAX_THREADS:
        raise ValueError(f"threads must be an integer in [1, {MAX_THREADS}], got {threads!r}")
    return int(threads)


@intrinsic
def _call_wait(typingctx, fn, barrier):
    """``((int (*)(void *)) fn)(barrier)``: the function at address ``fn`` on ``barrier``."""
    sig = types.int32(types.uintp, types.uintp)

    def codegen(context, builder, signature, args):
        i8p = ir.IntType(8).as_pointer()
        fty = ir.FunctionType(ir.IntType(32), [i8p])
        f = builder.inttoptr(args[0], fty.as_pointer())
        return builder.call(f, [builder.inttoptr(args[1], i8p)])

    return sig, codegen


@njit(cache=True, inline="always")
def barrier_wait(sync):
    """Wait until every member of the team has called it (``sync`` = :attr:`Team.sync`: the
    barrier's address and that of ``pthread_barrier_wait``). One member alone returns at once."""
    if sync[2] > 1:
        _call_wait(sync[1], sync[0])


class Team:
    """k threads for the kernels of :mod:`.threaded`: :meth:`run` calls ``fn(*args, member)`` on
    every member (the caller is member 0) and returns member 0's result once all are done.

    ``sync`` (3,) uintp: (barrier address, wait function address, k), the compiled kernels'
    handle on the barrier. The workers are daemon threads that sleep on a lock between calls
    and end when the team is closed or garbage-collected.
    """

    def __init__(self, threads: int):
        self.size = check_threads(threads)
        self._barrier = np.zeros(_BARRIER_BYTES // 8, np.uint64)
        if self.size > 1 and _init(self._barrier.ctypes.data, None, self.size) != 0:
            raise OSError(ctypes.get_errno(), "pthread_barrier_init failed")
        self.sync = np.array([self._barrier.ctypes.data, WAIT_ADDRESS, self.size], np.uintp)
        self._jobs: list[tuple | None] = [None] * self.size
        self._go = [threading.Semaphore(0) for _ in range(self.size)]
        self._done = threading.Semaphore(0)
        self._errors: list[BaseException] = []
        self._workers = [threading.Thread(target=_serve, args=(weakref.ref(self), m, self._go[m]),
                                          name=f"delay-vicsek-{m}", daemon=True)
                         for m in range(1, self.size)]
        for w in self._workers:
            w.start()
        self._closer = weakref.finalize(self, _close, self._go[1:], self._workers,
                                        self._barrier, self.size)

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


def _close(gos, workers, barrier, size) -> None:
    for go in gos:
        go.release()               # a worker finding no job ends
    for w in workers:
        if w is not threading.current_thread():
            w.join(timeout=1.0)
    if size > 1:
        _destroy(barrier.ctypes.data)
