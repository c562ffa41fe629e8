"""rosbag2's metadata YAML: its text written as rosbag2 writes it, a metadata.yaml read back.

:func:`yaml_dump` writes metadata.yaml's ``rosbag2_bagfile_information``, the MCAP ``rosbag2``
metadata record's ``serialized_metadata`` and a channel's ``offered_qos_profiles``. Deterministic:
keys in the order given; a string plain if it is made of name characters and YAML reads it back
as the same string, else double-quoted (JSON); ``~`` for None, ``{}`` and ``[]`` for empty
collections.

:func:`load_metadata` reads a bag's metadata.yaml and checks what a reader relies on (the storage
is MCAP, message counts are integers >= 0), raising :class:`~msg_tools.errors.BagError`.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Mapping

import yaml

from .errors import BagError

__all__ = ["STORAGE_IDENTIFIER", "yaml_dump", "load_metadata"]

#: metadata.yaml's ``storage_identifier``: the only storage written and read here.
STORAGE_IDENTIFIER = "mcap"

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


def load_metadata(path: Path) -> dict:
    """The ``rosbag2_bagfile_information`` mapping of the metadata.yaml at ``path``, checked:
    the keys a reader needs are there, the storage is MCAP, every message count is an integer
    >= 0, the file and topic lists have their shape; BagError naming what is wrong."""
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise BagError(f"cannot read bag metadata '{path}': {exc}") from None
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise BagError(f"'{path}' has no rosbag2_bagfile_information mapping")
    for key in ("version", "storage_identifier", "relative_file_paths", "message_count",
                "topics_with_message_count"):
        if key not in info:
            raise BagError(f"'{path}' lacks rosbag2_bagfile_information.{key}")
    if info["storage_identifier"] != STORAGE_IDENTIFIER:
        raise BagError(f"'{path}': storage_identifier is {info['storage_identifier']!r}; only "
                       f"'mcap' bags are supported")
    _check_count(path, "message_count", info["message_count"])
    files = info["relative_file_paths"]
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        raise BagError(f"'{path}': relative_file_paths = {files!r} is not a list of file names")
    topics = info["topics_with_message_count"]
    if not isinstance(topics, list):
        raise BagError(f"'{path}': topics_with_message_count = {topics!r:.60} is not a list")
    for k, entry in enumerate(topics):
        name = entry.get("topic_metadata", {}).get("name") if isinstance(entry, dict) else None
        if not isinstance(name, str) or not isinstance(entry["topic_metadata"], dict):
            raise BagError(f"'{path}': topics_with_message_count[{k}] has no "
                           f"topic_metadata.name")
        _check_count(path, f"topics_with_message_count[{k}] ({name}).message_count",
                     entry.get("message_count"))
    for k, entry in enumerate(info.get("files") or []):
        if not isinstance(entry, dict):
            raise BagError(f"'{path}': files[{k}] = {entry!r:.60} is not a mapping")
        _check_count(path, f"files[{k}].message_count", entry.get("message_count", 0))
    return info


def _check_count(path: Path, what: str, value: object) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise BagError(f"'{path}': {what} = {value!r:.60} is not a message count (an integer "
                       f">= 0); the metadata is damaged")
