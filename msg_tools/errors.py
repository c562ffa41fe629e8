"""Errors raised by :mod:`msg_tools` (both are ``ValueError`` subclasses, per CONVENTIONS)."""


class MsgError(ValueError):
    """Bad input to a CDR codec: wrong shape, non-finite value, bad stamp or frame_id, or bytes
    that are not a well-formed message of the expected type."""


class BagError(ValueError):
    """A bag cannot be written or read as asked: path exists, unknown topic, bad QoS, missing or
    inconsistent metadata, truncated file (use ``recover=True``)."""
