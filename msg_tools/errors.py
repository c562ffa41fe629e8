"""Errors raised by :mod:`msg_tools` (both are ``ValueError`` subclasses, per CONVENTIONS), and
the one integer check that raises them."""
from __future__ import annotations

import operator

import numpy as np


class MsgError(ValueError):
    """Bad input to a CDR codec: wrong shape, non-finite value, bad stamp or frame_id, or bytes
    that are not a well-formed message of the expected type."""


class BagError(ValueError):
    """A bag cannot be written or read as asked: path exists, unknown topic, bad QoS, missing or
    inconsistent metadata, truncated file (use ``recover=True``)."""


def checked_integer(value: object, what: str, error: type[ValueError],
                    kind: str = "an integer") -> int:
    """``value`` as a Python int (anything with ``__index__``: int, the numpy integers), else
    ``error`` saying that ``what`` must be ``kind``: a bool is refused (an int to Python, never a
    count or a stamp here), and so is anything without ``__index__`` (a float, a string). The
    range is the caller's to check."""
    if isinstance(value, (bool, np.bool_)):
        raise error(f"{what} must be {kind}, got bool {value!r}")
    try:
        return operator.index(value)
    except TypeError:
        raise error(f"{what} must be {kind}, got {type(value).__name__} {value!r}") from None
