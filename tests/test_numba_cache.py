"""The package's numba cache follows its sources (delay_vicsek_ros._numba_cache).

numba invalidates a cached function only when its own file changes; a caller in another file
keeps the callee's old code. A throwaway package with the caller and the callee in two files
shows it, and shows that :func:`refresh` at import time gives the edited callee's numbers.
"""
from __future__ import annotations

import os
import subprocess
import sys

import pytest

from delay_vicsek_ros import _numba_cache

CALLEE = "from numba import njit\n\n\n@njit(cache=True)\ndef g(x):\n    return x + {k}\n"
CALLER = ("from numba import njit\n\nfrom .callee import g\n\n\n"
          "@njit(cache=True)\ndef f(x):\n    return g(x) * 10\n")
INIT = ("import os\n{guard}from .engine.caller import f\n")
GUARD = ("from delay_vicsek_ros import _numba_cache\n"
         "_numba_cache.refresh(os.path.dirname(os.path.abspath(__file__)))\n")


def _package(tmp_path, guard: bool):
    pkg = tmp_path / ("guarded" if guard else "plain")
    (pkg / "engine").mkdir(parents=True)
    (pkg / "__init__.py").write_text(INIT.format(guard=GUARD if guard else ""))
    (pkg / "engine" / "__init__.py").write_text("")
    (pkg / "engine" / "caller.py").write_text(CALLER)
    (pkg / "engine" / "callee.py").write_text(CALLEE.format(k=1))
    return pkg


def _run(pkg) -> int:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(pkg.parent), *sys.path]))
    out = subprocess.run([sys.executable, "-c", f"import {pkg.name}; print({pkg.name}.f(1))"],
                         env=env, capture_output=True, text=True, timeout=120, check=True)
    return int(out.stdout.strip())


def _edit_callee(pkg, k: int) -> None:
    path = pkg / "engine" / "callee.py"
    stat = path.stat()
    path.write_text(CALLEE.format(k=k))
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns + 10**9))   # a later mtime, surely


@pytest.mark.parametrize("guard", [False, True])
def test_an_edited_callee_reaches_its_cached_caller(tmp_path, guard):
    pkg = _package(tmp_path, guard)
    assert _run(pkg) == 20                  # g(1) = 2; both cached now
    assert _run(pkg) == 20                  # from the cache
    _edit_callee(pkg, 5)                    # g(1) = 6
    if guard:
        assert _run(pkg) == 60              # the caches were dropped and rebuilt
        assert _run(pkg) == 60              # and are used again (the digest is recorded)
        assert list((pkg / "engine").rglob("*.nbi"))
    else:
        assert _run(pkg) == 20              # numba alone: the caller's stale copy of g


def test_refresh_deletes_only_when_the_sources_change(tmp_path):
    root = tmp_path / "pkg"
    cache = root / "engine" / "__pycache__"
    cache.mkdir(parents=True)
    (root / "engine" / "a.py").write_text("x = 1\n")
    other = root / "nodes" / "__pycache__"
    other.mkdir(parents=True)
    files = [cache / "a.f-1.py311.nbi", cache / "a.f-1.py311.1.nbc", other / "n.g-1.py311.nbi"]

    def populate():
        for f in files:
            f.write_text("")

    populate()
    assert _numba_cache.refresh(str(root), ("engine",))          # no digest recorded yet
    assert [f.exists() for f in files] == [False, False, True]   # only under the given dirs
    populate()
    assert not _numba_cache.refresh(str(root), ("engine",))      # same sources: kept
    assert all(f.exists() for f in files)
    (root / "engine" / "a.py").write_text("x = 2\n")
    assert _numba_cache.refresh(str(root), ("engine",))
    assert not files[0].exists() and not files[1].exists()
    assert (root / _numba_cache.STAMP).read_text().strip() == _numba_cache.sources_digest(
        str(root), ("engine",))
