"""The package's import layers, read from the source (ast): no import cycle, no upward import,
and no module importing another module's private (``_name``) names.

The layers, lowest first (docs/python-api.md shows the same table). A module may import modules
of its own layer or of the layers below it; every import counts, also one inside a function.

0. ``errors``, ``spec``, ``_numba_cache``, ``_version``: leaves, importing nothing of the package
1. ``engine`` (with the schema, ``engine/schema.py``)
2. ``params`` (config files), ``cli_args``, ``observables``, ``analysis``, ``theory``, ``batch``,
   ``report``, and ``msg_tools`` (the message and bag codecs, a package of their own)
3. ``experiments``, ``nodes``, ``viz``
4. ``cli`` and the package's ``__init__`` (the public facade): nothing imports them
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("delay_vicsek_ros", "msg_tools")

LAYERS = {
    "delay_vicsek_ros.errors": 0, "delay_vicsek_ros.spec": 0, "delay_vicsek_ros._numba_cache": 0,
    "delay_vicsek_ros._version": 0,
    "delay_vicsek_ros.engine": 1,
    "delay_vicsek_ros.params": 2, "delay_vicsek_ros.cli_args": 2,
    "delay_vicsek_ros.observables": 2, "delay_vicsek_ros.analysis": 2,
    "delay_vicsek_ros.theory": 2, "delay_vicsek_ros.batch": 2, "delay_vicsek_ros.report": 2,
    "msg_tools": 2,
    "delay_vicsek_ros.experiments": 3, "delay_vicsek_ros.nodes": 3, "delay_vicsek_ros.viz": 3,
    "delay_vicsek_ros.cli": 4, "delay_vicsek_ros": 4,
}


def modules() -> dict[str, Path]:
    """Every module of the packages: dotted name -> file."""
    out = {}
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = path
    return out


def imports(name: str, path: Path, known: dict) -> set[str]:
    """The package modules that module ``name`` imports (``from . import x`` names module x
    where x is a module, else the package)."""
    found = set()
    is_pkg = path.name == "__init__.py"
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name in known)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".") if is_pkg else name.split(".")[:-1]
                base = base[:len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module
            for a in node.names:
                sub = f"{mod}.{a.name}"
                if sub in known:
                    found.add(sub)
                elif mod in known:
                    found.add(mod)
    found.discard(name)
    return found


def layer(name: str) -> int:
    """The layer of module ``name``: that of its longest prefix in :data:`LAYERS`."""
    parts = name.split(".")
    for k in range(len(parts), 0, -1):
        prefix = ".".join(parts[:k])
        if prefix in LAYERS:
            return LAYERS[prefix]
    raise KeyError(name)


def graph() -> dict[str, set[str]]:
    known = modules()
    return {name: imports(name, path, known) for name, path in known.items()}


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan, iterative)."""
    index, low, on, stack, out = {}, {}, set(), [], []
    counter = 0
    for root in edges:
        if root in index:
            continue
        work = [(root, iter(sorted(edges[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(edges[w]))))
                    break
                if w in on:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
    return out


def test_every_module_has_a_layer():
    unplaced = [m for m in modules() if not any(
        m == k or m.startswith(k + ".") for k in LAYERS)]
    assert not unplaced, f"modules in no layer (add them to LAYERS and docs/python-api.md): {unplaced}"


def test_no_import_cycle():
    found = cycles(graph())
    assert not found, "import cycles: " + "; ".join(" <-> ".join(c) for c in found)


def test_no_upward_import():
    edges = graph()
    upward = sorted(f"{a} (layer {layer(a)}) imports {b} (layer {layer(b)})"
                    for a, targets in edges.items() for b in targets if layer(b) > layer(a))
    assert not upward, "upward imports:\n" + "\n".join(upward)


def test_theory_imports_no_analysis():
    """theory and analysis share layer 2 one way: analysis may use theory's formulas (the
    mean-field slope of the stream analysis), theory never imports analysis."""
    edges = graph()
    back = sorted(f"{a} imports {b}" for a, targets in edges.items() for b in targets
                  if a.startswith("delay_vicsek_ros.theory")
                  and b.startswith("delay_vicsek_ros.analysis"))
    assert not back, "theory imports analysis:\n" + "\n".join(back)
    assert "delay_vicsek_ros.theory.mean_field" in edges["delay_vicsek_ros.analysis.stream"]


def private_imports() -> list[str]:
    """``from <package module> import _name`` where ``_name`` is not a module: a module using
    another's private name (what it uses should be public there)."""
    known = modules()
    out = []
    for name, path in known.items():
        is_pkg = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.ImportFrom):
                continue
            if node.level:
                base = name.split(".") if is_pkg else name.split(".")[:-1]
                base = base[:len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod not in known:
                continue
            out += [f"{name} imports {mod}.{a.name}" for a in node.names
                    if a.name.startswith("_") and not a.name.startswith("__")
                    and f"{mod}.{a.name}" not in known]
    return sorted(out)


def test_no_module_imports_a_private_name_of_another():
    found = private_imports()
    assert not found, "private names used across modules:\n" + "\n".join(found)


def test_the_checks_find_a_cycle_and_an_upward_import():
    """The graph reader and the two checks on a known graph (so that a silent reader cannot pass
    the tests above)."""
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []
    edges = graph()
    assert "delay_vicsek_ros.engine.simulation" in edges["delay_vicsek_ros.cli"] or any(
        b.startswith("delay_vicsek_ros.engine") for b in edges["delay_vicsek_ros.batch"])
    assert "delay_vicsek_ros.errors" in edges["delay_vicsek_ros.spec"]
    assert layer("delay_vicsek_ros.engine.neighbours.metric_simd") == 1
    assert layer("delay_vicsek_ros.cli") == 4 > layer("delay_vicsek_ros.experiments.sweep")


@pytest.mark.parametrize("doc", ["docs/python-api.md"])
def test_the_layers_are_documented(doc):
    text = (ROOT / doc).read_text(encoding="utf-8")
    for name in LAYERS:
        short = name.removeprefix("delay_vicsek_ros.")
        if name != "delay_vicsek_ros":
            assert f"`{short}`" in text, f"{doc} does not name layer member {short!r}"
