"""Interrupt-safe sections of bag writing: SIGINT and SIGTERM are held until a write is complete.

A Ctrl-C that lands inside the MCAP chunk finalisation leaves a file whose summary counts a chunk
that the indexed readers never find (or a chunk whose index records are cut short). Inside
:func:`deferred_signals` a SIGINT or SIGTERM is only remembered; when the outermost section ends,
the handlers that were installed before are put back and each remembered signal is raised again,
so it reaches exactly the handler it would have reached (``KeyboardInterrupt`` for the default
SIGINT handler, the process's own handler, or termination for the default SIGTERM) — just after
the write instead of in the middle of it.

Only the main thread can install signal handlers, and only the main thread ever runs them (so a
``KeyboardInterrupt`` can never land inside a write made by another thread): elsewhere the section
does nothing.
"""
from __future__ import annotations

import functools
import signal
import threading

__all__ = ["DEFERRED_SIGNALS", "deferred_signals", "interrupt_safe"]

#: the signals held back during a write
DEFERRED_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class _Deferral:
    """Re-entrant: nested sections (``close`` calls ``flush``) defer until the outermost ends."""

    def __init__(self) -> None:
        self.depth = 0
        self.saved: dict[int, object] = {}
        self.pending: list[int] = []

    def _remember(self, signum: int, frame) -> None:  # noqa: ARG002 - the handler signature
        if signum not in self.pending:
            self.pending.append(signum)

    def __enter__(self) -> "_Deferral":
        if threading.current_thread() is not threading.main_thread():
            return self
        if self.depth == 0:
            self.saved = {}
            for signum in DEFERRED_SIGNALS:
                previous = signal.getsignal(signum)
                if previous is None:   # installed outside Python: cannot be put back, leave it
                    continue
                signal.signal(signum, self._remember)
                self.saved[signum] = previous
        self.depth += 1
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if threading.current_thread() is not threading.main_thread():
            return
        self.depth -= 1
        if self.depth:
            return
        for signum, previous in self.saved.items():
            signal.signal(signum, previous)
        self.saved = {}
        pending, self.pending = self.pending, []
        _raise_all(pending)


def _raise_all(pending: list[int]) -> None:
    """Raise each signal again, now delivered to the handler that was installed; a handler
    that raises (KeyboardInterrupt) does not swallow the signals after it."""
    if pending:
        try:
            signal.raise_signal(pending[0])
        finally:
            _raise_all(pending[1:])


_DEFERRAL = _Deferral()


def interrupt_safe(method):
    """Decorator: run ``method`` inside :func:`deferred_signals`."""
    @functools.wraps(method)
    def wrapper(*args, **kwargs):
        with _DEFERRAL:
            return method(*args, **kwargs)
    return wrapper


def deferred_signals() -> _Deferral:
    """Context manager: hold SIGINT/SIGTERM until the (outermost) section ends, then deliver
    them to the handlers installed before it. Re-entrant; a no-op outside the main thread."""
    return _DEFERRAL
