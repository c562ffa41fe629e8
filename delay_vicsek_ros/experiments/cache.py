"""On-disk cache of finished realizations (resumable sweeps).

One ``.npz`` file per realization, named by the SHA-256 of a canonical JSON of everything that
determines its content: the task kind, the fully resolved parameters (seed included), the reduction
options and the *code version* — the package version plus a hash of the source files the result
depends on (the engine with its part packages, the parameters and their specs, observables, the
signal helpers and this package's reduction and task code). Editing any of them invalidates the
cache instead of silently reusing stale numbers.

Writes are atomic (temporary file + ``os.replace``), so a run killed mid-write leaves no torn
entry; an unreadable entry is treated as missing.
"""
from __future__ import annotations

import hashlib
import json
import os
import tempfile
import zipfile
from functools import lru_cache
from typing import Any, Mapping

import numpy as np

__all__ = ["code_version", "current_code_version", "use_code_version", "task_key", "ResultCache", "MemoryCache", "DEFAULT_CACHE_DIR"]

DEFAULT_CACHE_DIR = os.path.join(".cache", "delay_vicsek_ros")

_SOURCES = ("engine", "params.py", "spec.py", "observables.py", os.path.join("analysis", "signal.py"),
            os.path.join("experiments", "summaries.py"), os.path.join("experiments", "tasks.py"))


_OVERRIDE: list[str] = []


def use_code_version(version: str | None) -> None:
    """Key tasks by ``version`` instead of the current code version (None: back to current).

    For re-analysing realizations cached by an earlier code version after an edit known not to
    change them; the figure's JSON then records the version whose realizations it used.
    """
    _OVERRIDE.clear()
    if version:
        _OVERRIDE.append(str(version))


def code_version() -> str:
    """The version tasks are keyed by: :func:`current_code_version` unless overridden."""
    return _OVERRIDE[0] if _OVERRIDE else current_code_version()


@lru_cache(maxsize=1)
def current_code_version() -> str:
    """``<package version>+<12 hex digits>`` of the sources that determine a realization."""
    from .._version import __version__

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    h = hashlib.sha256()
    for rel in _SOURCES:
        path = os.path.join(root, rel)
        files = (sorted(os.path.join(d, f) for d, _, names in os.walk(path) for f in names
                        if f.endswith(".py")) if os.path.isdir(path) else [path])
        for f in files:
            h.update(os.path.relpath(f, root).encode())
            with open(f, "rb") as fh:
                h.update(fh.read())
    return f"{__version__}+{h.hexdigest()[:12]}"


def _canonical(obj: Any) -> Any:
    if isinstance(obj, Mapping):
        return {str(k): _canonical(v) for k, v in sorted(obj.items())}
    if isinstance(obj, (list, tuple)):
        return [_canonical(v) for v in obj]
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return repr(float(obj))            # exact round-trip of the binary value
    return obj


def task_key(kind: str, params: Mapping[str, Any], options: Mapping[str, Any]) -> str:
    """SHA-256 hex key of (kind, resolved parameters incl. seed, options, code version)."""
    doc = {"kind": kind, "params": params, "options": options, "code": code_version()}
    text = json.dumps(_canonical(doc), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


class ResultCache:
    """Directory of ``<key[:2]>/<key>.npz`` files."""

    def __init__(self, directory: str | os.PathLike):
        self.directory = os.fspath(directory)

    def _path(self, key: str) -> str:
        return os.path.join(self.directory, key[:2], key + ".npz")

    def __contains__(self, key: str) -> bool:
        return os.path.isfile(self._path(key))

    def load(self, key: str) -> dict[str, np.ndarray] | None:
        path = self._path(key)
        try:
            with np.load(path, allow_pickle=False) as z:
                return {k: z[k] for k in z.files if k != "__meta__"}
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
            return None

    def save(self, key: str, result: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> None:
        path = self._path(key)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=os.path.dirname(path), suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, __meta__=np.asarray(json.dumps(_canonical(dict(meta)))),
                         **{k: np.asarray(v) for k, v in result.items()})
            os.replace(tmp, path)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise


class MemoryCache:
    """The same interface, in memory (``--no-cache``: nothing is written to disk)."""

    def __init__(self):
        self._store: dict[str, dict[str, np.ndarray]] = {}
        self.directory = None

    def __contains__(self, key: str) -> bool:
        return key in self._store

    def load(self, key: str) -> dict[str, np.ndarray] | None:
        return self._store.get(key)

    def save(self, key: str, result: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> None:
        self._store[key] = dict(result)
