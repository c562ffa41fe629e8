"""The package's user-facing errors: one base class, :class:`UserError`.

Every error that bad input can cause (a parameter, a command, a file, an option) is a
:class:`UserError` or a subclass of it, with a message that names the value and the valid range.
The command line and the nodes report a ``UserError`` in one line, without a traceback; anything
else is a bug. ``UserError`` is a ``ValueError``, so library callers may catch either.

This module imports nothing: every layer of the package may import it.
"""
from __future__ import annotations

__all__ = ["UserError", "ParameterError", "CommandError"]


class UserError(ValueError):
    """Bad input, reported to the user in one line (the CLI exits with status 2)."""


class ParameterError(UserError):
    """A parameter value is missing, of the wrong type or out of range."""


class CommandError(UserError):
    """A leader command is malformed (unknown rule, bad indices, non-finite angle...)."""
