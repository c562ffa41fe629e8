"""numba's on-disk cache of this package, kept consistent with its sources.

numba invalidates a cached function only when *its own* source file changes. A cached function
that calls one from another file keeps the callee's old machine code, linked into its own cache
entry, after that file is edited (numba's documentation, "Notes on caching"): after an edit or a
``git pull`` in a source checkout, ``kernel.run_cells`` could go on running yesterday's
``vicsek_kernel`` — old numbers under the new code version of the result cache.

:func:`refresh` is called once per process, at the package's import (before any compiled
function is loaded): it hashes the sources of the directories that define compiled functions
and compares the digest with the one recorded in ``__pycache__/numba-sources.sha256``; if they
differ (or none is recorded) it deletes the numba index and data files (``*.nbi``, ``*.nbc``)
under those directories, so that every function is compiled afresh from the current sources,
and records the new digest. A read-only install (numba then caches elsewhere, and an upgrade
replaces every file) is left alone.
"""
from __future__ import annotations

import hashlib
import os
import tempfile

__all__ = ["COMPILED_DIRS", "STAMP", "sources_digest", "refresh"]

#: the package's directories whose modules define cached ``@njit`` functions
COMPILED_DIRS = ("engine", "theory")
#: the recorded digest, relative to the package root
STAMP = os.path.join("__pycache__", "numba-sources.sha256")


def _walk(root: str, dirs, suffixes):
    for d in dirs:
        for path, subdirs, names in os.walk(os.path.join(root, d)):
            subdirs.sort()
            for name in sorted(names):
                if name.endswith(suffixes):
                    yield os.path.join(path, name)


def sources_digest(root: str, dirs=COMPILED_DIRS) -> str:
    """SHA-256 of the ``.py`` files under ``dirs`` of ``root`` (their paths and contents)."""
    h = hashlib.sha256()
    for f in _walk(root, dirs, (".py",)):
        h.update(os.path.relpath(f, root).encode())
        with open(f, "rb") as fh:
            h.update(fh.read())
    return h.hexdigest()


def refresh(root: str, dirs=COMPILED_DIRS) -> bool:
    """Delete numba's cache files under ``dirs`` of ``root`` if the sources changed since the
    digest was recorded; returns True if it did. Errors (a read-only tree, a file another
    process removed first) are ignored: numba then compiles or caches as it would anyway."""
    stamp = os.path.join(root, STAMP)
    try:
        digest = sources_digest(root, dirs)
    except OSError:
        return False
    try:
        with open(stamp) as fh:
            if fh.read().strip() == digest:
                return False
    except OSError:
        pass
    if not os.access(root, os.W_OK):
        return False
    for f in _walk(root, dirs, (".nbi", ".nbc")):
        try:
            os.remove(f)
        except OSError:
            pass
    try:
        os.makedirs(os.path.dirname(stamp), exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=os.path.dirname(stamp), suffix=".tmp")
        with os.fdopen(fd, "w") as fh:
            fh.write(digest + "\n")
        os.replace(tmp, stamp)
    except OSError:
        pass
    return True
