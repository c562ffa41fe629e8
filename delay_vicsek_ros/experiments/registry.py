"""A registry of definitions by name, filled by importing the modules that define them, and the
interface the shared drivers use of a figure's or a study's definition.

The figures (:mod:`.figures`), the studies (:mod:`.studies`) and the rule analyses
(:mod:`.rule_analyses`: the per-rule reductions and the cross-group tables) are each a
:class:`Registry`: a definition module calls :meth:`Registry.register` at import, and
:meth:`Registry.get` imports the registry's modules on first use. The registry lives in a module
of its own (``figures/registry.py``, ``studies/registry.py``, ``rule_analyses/registry.py``) that
the definition modules import, so no definition module imports the package that lists it.

:class:`Definition` is what :func:`~.reproduce.run_definition` and
:func:`~.reproduce.write_outputs` need of a figure (:class:`~.figures.FigureDef`) or a study
(:class:`~.studies.StudyDef`).
"""
from __future__ import annotations

import importlib
import pkgutil
from typing import Any, Callable, Generic, Iterator, Mapping, Protocol, TypeVar

__all__ = ["Registry", "Definition"]

T = TypeVar("T")
_MISSING: Any = object()


class Definition(Protocol):
    """A figure or a study: its name, its size configurations and four functions of a size
    configuration ``cfg`` (``tasks(cfg)`` -> ``{name: Task}``; ``compute(cfg, runs)`` -> result;
    ``claims(cfg, result)`` -> claims; ``plot(cfg, result, path)`` -> the PNG's path), the
    readings it uses, and :meth:`identity`."""

    label: str
    sizes: Mapping[str, Mapping[str, Any]]
    readings: tuple[str, ...]
    tasks: Callable[[Mapping[str, Any]], dict]
    compute: Callable[[Mapping[str, Any], dict], dict]
    claims: Callable[[Mapping[str, Any], dict], list]
    plot: Callable[[Mapping[str, Any], dict, str], str]

    def identity(self) -> dict:
        """What the definition is, as the first entries of its ``<label>.json``."""


class Registry(Generic[T]):
    """Definitions of the modules ``package.<name>`` for each name in ``modules`` (None: every
    module of the package), imported on the first :meth:`get`; each is registered under its
    attribute ``key`` (default ``label``), once."""

    def __init__(self, package: str, modules: tuple[str, ...] | None = None, *,
                 key: str = "label"):
        self.package = package
        self.modules = modules
        self.key = key
        self._items: dict[str, T] = {}
        self._loaded = False

    def register(self, item: T) -> T:
        """Add ``item`` under its key (a definition module calls this at import); ValueError if
        the key is taken."""
        name = getattr(item, self.key)
        if name in self._items:
            raise ValueError(f"{type(item).__name__} {name!r} is registered twice")
        self._items[name] = item
        return item

    def remove(self, name: str) -> T:
        """Take the definition registered under ``name`` out (and return it)."""
        self.load()
        return self._items.pop(name)

    def registered(self) -> tuple[T, ...]:
        """The definitions registered so far, in registration order (imports nothing)."""
        return tuple(self._items.values())

    def load(self) -> None:
        """Import every module of the registry (idempotent)."""
        if not self._loaded:
            names = self.modules
            if names is None:
                pkg = importlib.import_module(self.package)
                names = sorted(m.name for m in pkgutil.iter_modules(pkg.__path__))
            for name in names:
                importlib.import_module(f"{self.package}.{name}")
            self._loaded = True

    def get(self, name: str, default: Any = _MISSING) -> T:
        """The definition registered under ``name`` (KeyError if none, unless ``default``)."""
        self.load()
        if default is _MISSING:
            return self._items[name]
        return self._items.get(name, default)

    def values(self) -> tuple[T, ...]:
        """Every definition, in registration order."""
        self.load()
        return tuple(self._items.values())

    def __getitem__(self, name: str) -> T:
        return self.get(name)

    def __contains__(self, name: object) -> bool:
        self.load()
        return name in self._items

    def __iter__(self) -> Iterator[str]:
        self.load()
        return iter(self._items)

    def __len__(self) -> int:
        self.load()
        return len(self._items)
