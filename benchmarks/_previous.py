"""Code of an earlier revision, for the benchmarks that time it against this tree in alternating
rounds: a module read from git (``git show REV:PATH``) and imported under a name of its own,
without numba's on-disk cache (so the two versions never share compiled code)."""
from __future__ import annotations

import importlib.util
import os
import subprocess
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def git_source(rev: str, path: str) -> str:
    """The text of ``path`` at git revision ``rev``; exits with one line if git cannot give it."""
    try:
        return subprocess.run(["git", "-C", ROOT, "show", f"{rev}:{path}"], check=True,
                              capture_output=True, text=True).stdout
    except (OSError, subprocess.CalledProcessError) as exc:
        sys.exit(f"cannot read {path} at {rev} from git: {exc}")


def short_rev(rev: str) -> str:
    """The abbreviated commit of ``rev``."""
    try:
        return subprocess.run(["git", "-C", ROOT, "rev-parse", "--short", rev], check=True,
                              capture_output=True, text=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError) as exc:
        sys.exit(f"cannot resolve git revision {rev}: {exc}")


def export_tree(rev: str, dest: str) -> str:
    """The whole tree of revision ``rev`` written into the new directory ``dest`` (``git
    archive``): a package another process can import with PYTHONPATH=dest. Returns ``dest``."""
    os.mkdir(dest)
    try:
        archive = subprocess.run(["git", "-C", ROOT, "archive", rev], capture_output=True,
                                 check=True).stdout
        subprocess.run(["tar", "-x", "-C", dest], input=archive, check=True)
    except (OSError, subprocess.CalledProcessError) as exc:
        sys.exit(f"cannot export revision {rev} from git: {exc}")
    return dest


def load_module(source: str, name: str, tmp: str):
    """Import ``source`` as module ``name`` (a dotted name inside the package lets its relative
    imports resolve there) from a file in ``tmp``, with ``cache=True`` turned off."""
    path = os.path.join(tmp, name.rsplit(".", 1)[-1] + ".py")
    with open(path, "w") as fh:
        fh.write(source.replace("cache=True", "cache=False"))
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def straight_ring(n: int, tau: int, box: float, speed: float = 0.5, seed: int = 1):
    """A periodic flock's ring buffer (τ+1 slots of positions and headings) after straight motion
    along +x before t = 0 from uniform positions: (positions, headings), fresh arrays."""
    depth = tau + 1
    pos0 = np.random.default_rng(seed).random((n, 2)) * box
    rp, rh = np.empty((depth, n, 2)), np.empty((depth, n, 2))
    for s in range(depth):
        rp[s] = (pos0 + speed * np.array([s - tau, 0.0])) % box
        rh[s] = (1.0, 0.0)
    return rp, rh
