"""Interrupt-safe sections of bag writing: SIGINT and SIGTERM are held until a write is complete.

A Ctrl-C that lands inside the MCAP chunk finalisation leaves a file whose summary counts a chunk
that the indexed readers never find (or a chunk whose index records are cut short). Inside
:func:`deferred_signals` a SIGINT or SIGTERM is only remembered; when the outermost section ends,
it is delivered to the handler that was installed before — ``KeyboardInterrupt`` for Python's
default SIGINT handler, the process's own handler, termination for the default SIGTERM — just
after the write instead of in the middle of it.

Holding costs almost nothing while a :class:`~msg_tools.BagWriter` is open: the writer installs
one forwarding handler for its lifetime (:meth:`_Deferral.acquire`), and a section only counts
its depth. A section outside any writer's lifetime installs and restores the handler itself
(slower: two ``signal.signal`` calls per signal). A handler that someone installs while a writer is
open replaces the forwarder and is left in place when the writer closes.

Only the main thread can install signal handlers, and only the main thread ever runs them (so a
``KeyboardInterrupt`` can never land inside a write made by another thread): elsewhere the
sections do nothing.
"""
from __future__ import annotations

import functools
import signal
import threading

__all__ = ["DEFERRED_SIGNALS", "deferred_signals", "interrupt_safe"]

#: the signals held back during a write
DEFERRED_SIGNALS = (signal.SIGINT, signal.SIGTERM)


_MAIN_THREAD = threading.main_thread().ident


def _main_thread() -> bool:
    return threading.get_ident() == _MAIN_THREAD


class _Deferral:
    """Re-entrant: nested sections (``close`` calls ``flush``) defer until the outermost ends."""

    def __init__(self) -> None:
        self.depth = 0
        self.users = 0                       # open writers holding the forwarder installed
        self.saved: dict[int, object] = {}   # signal -> the handler the forwarder replaced
        self.pending: list[int] = []
        self._temporary = False              # installed by a section, not by a writer

    # -- the forwarding handler --------------------------------------------------------------
    def _handler(self, signum: int, frame) -> None:
        if self.depth > 0:
            if signum not in self.pending:
                self.pending.append(signum)
            return
        self._deliver(signum, frame)

    def _deliver(self, signum: int, frame) -> None:
        # (no handler saved: Python's own — KeyboardInterrupt for SIGINT, never a silent death)
        previous = self.saved.get(signum, signal.default_int_handler
                                  if signum == signal.SIGINT else signal.SIG_DFL)
        if callable(previous):
            previous(signum, frame)          # default_int_handler raises KeyboardInterrupt
        elif previous != signal.SIG_IGN:     # SIG_DFL: let the system act on it
            self._uninstall()
            if signal.getsignal(signum) == self._handler:
                signal.signal(signum, signal.SIG_DFL)   # (never back into this handler)
            signal.raise_signal(signum)

    def _install(self) -> None:
        for signum in DEFERRED_SIGNALS:
            current = signal.getsignal(signum)
            if current is None or current == self._handler:
                continue                     # set outside Python, or already ours
            self.saved[signum] = current
            signal.signal(signum, self._handler)

    def _uninstall(self) -> None:
        kept = {}
        for signum, previous in self.saved.items():
            if signal.getsignal(signum) == self._handler:
                signal.signal(signum, previous)
            else:
                # someone replaced the forwarder and keeps it: theirs stays; should they put
                # the forwarder back when they are done, it still forwards to ``previous``
                kept[signum] = previous
        self.saved = kept

    # -- a writer's lifetime -----------------------------------------------------------------
    def acquire(self) -> None:
        """Keep the forwarder installed until the matching :meth:`release` (BagWriter)."""
        if _main_thread():
            if any(signal.getsignal(s) != self._handler for s in DEFERRED_SIGNALS):
                self._install()              # (not installed, or replaced since)
            self._temporary = False          # an enclosing section must not remove it now
            self.users += 1

    def release(self) -> None:
        if _main_thread() and self.users > 0:
            self.users -= 1
            if self.users == 0 and self.depth == 0:
                self._uninstall()

    # -- a section ---------------------------------------------------------------------------
    def __enter__(self) -> "_Deferral":
        if _main_thread():
            if self.depth == 0 and self.users == 0:
                self._install()
                self._temporary = True
            self.depth += 1
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if not _main_thread():
            return
        self.depth -= 1
        if self.depth:
            return
        pending, self.pending = self.pending, []
        try:
            self._deliver_all(pending)
        finally:
            if self._temporary or self.users == 0:
                self._temporary = False
                self._uninstall()

    def _deliver_all(self, pending: list[int]) -> None:
        """Deliver each held signal; one whose handler raises (KeyboardInterrupt) does not
        swallow the others."""
        if pending:
            try:
                self._deliver(pending[0], None)
            finally:
                self._deliver_all(pending[1:])


_DEFERRAL = _Deferral()


def interrupt_safe(method):
    """Decorator: run ``method`` inside :func:`deferred_signals` (while a writer holds the
    forwarding handler installed, only a depth count: a write of a small message costs about a
    microsecond more)."""
    deferral = _DEFERRAL

    @functools.wraps(method)
    def wrapper(*args, **kwargs):
        if deferral.users == 0 or threading.get_ident() != _MAIN_THREAD:
            with deferral:                  # no writer open, or another thread: the full way
                return method(*args, **kwargs)
        deferral.depth += 1
        try:
            return method(*args, **kwargs)
        finally:
            deferral.depth -= 1
            if deferral.depth == 0:
                pending, deferral.pending = deferral.pending, []
                try:
                    deferral._deliver_all(pending)
                finally:
                    if deferral.users == 0:      # the last writer closed inside this call
                        deferral._uninstall()
    return wrapper


def deferred_signals() -> _Deferral:
    """Context manager: hold SIGINT/SIGTERM until the (outermost) section ends, then deliver
    them to the handlers installed before it. Re-entrant; a no-op outside the main thread."""
    return _DEFERRAL


def hold_while_open() -> _Deferral:
    """The object whose ``acquire``/``release`` keep the forwarding handler installed for a
    writer's lifetime (so each write costs only a depth count)."""
    return _DEFERRAL
