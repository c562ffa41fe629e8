"""The YAML text of rosbag2's metadata, written as rosbag2 writes it (yaml-cpp's block style).

:func:`yaml_dump` writes metadata.yaml's ``rosbag2_bagfile_information``, the MCAP ``rosbag2``
metadata record's ``serialized_metadata`` and a channel's ``offered_qos_profiles``. Deterministic:
keys in the order given; a string plain if it is made of name characters and YAML reads it back
as the same string, else double-quoted (JSON); ``~`` for None, ``{}`` and ``[]`` for empty
collections.
"""

from __future__ import annotations

import json
import re
from typing import Mapping

import yaml

__all__ = ["yaml_dump"]

_PLAIN_RE = re.compile(r"^[A-Za-z_/][A-Za-z0-9_./\-]*$")


def _yaml_scalar(value: object) -> str:
    if value is None:
        return "~"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, Mapping):
        return "{}"  # only empty mappings get here
    if isinstance(value, (list, tuple)):
        return "[]"
    if isinstance(value, str):
        if _PLAIN_RE.match(value) and yaml.safe_load(value) == value:
            return value
        return json.dumps(value, ensure_ascii=False)  # a JSON string is a YAML double-quoted one
    raise TypeError(f"cannot write {type(value).__name__} to metadata YAML")  # internal misuse


def _yaml_block(value: object, indent: int) -> list[str]:
    pad = " " * indent
    lines: list[str] = []
    if isinstance(value, Mapping):
        for key, item in value.items():
            if isinstance(item, (Mapping, list, tuple)) and item:
                lines.append(f"{pad}{_yaml_scalar(key)}:")
                lines.extend(_yaml_block(item, indent + 2))
            else:
                lines.append(f"{pad}{_yaml_scalar(key)}: {_yaml_scalar(item)}")
    else:
        for item in value:  # a non-empty sequence
            if isinstance(item, (Mapping, list, tuple)) and item:
                sub = _yaml_block(item, indent + 2)
                sub[0] = f"{pad}- {sub[0][indent + 2:]}"
                lines.extend(sub)
            else:
                lines.append(f"{pad}- {_yaml_scalar(item)}")
    return lines


def yaml_dump(value: object) -> str:
    """YAML text of a mapping or sequence, without a trailing newline (like YAML::Dump)."""
    if not value:
        return _yaml_scalar(value)
    return "\n".join(_yaml_block(value, 0))
