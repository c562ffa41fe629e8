"""A registry of definitions by label, filled by importing the modules that define them.

The figures (:mod:`.figures`) and the studies (:mod:`.studies`) are each one :class:`Registry`:
a definition module calls :meth:`Registry.register` at import, and :meth:`Registry.get` imports
the registry's modules on first use. The registry lives in a module of its own (``figures/
registry.py``, ``studies/registry.py``) that the definition modules import, so no definition
module imports the package that lists it.
"""
from __future__ import annotations

import importlib
from typing import Generic, Iterator, TypeVar

__all__ = ["Registry"]

T = TypeVar("T")


class Registry(Generic[T]):
    """Definitions (objects with a ``label``) of the modules ``package.<name>`` for each name
    in ``modules``, imported on the first :meth:`get`."""

    def __init__(self, package: str, modules: tuple[str, ...]):
        self.package = package
        self.modules = modules
        self._items: dict[str, T] = {}
        self._loaded = False

    def register(self, item: T) -> T:
        """Add ``item`` under its label (a definition module calls this at import)."""
        self._items[item.label] = item
        return item

    def load(self) -> None:
        """Import every module of the registry (idempotent)."""
        if not self._loaded:
            for name in self.modules:
                importlib.import_module(f"{self.package}.{name}")
            self._loaded = True

    def get(self, label: str) -> T:
        """The definition registered under ``label`` (KeyError if none)."""
        self.load()
        return self._items[label]

    def __getitem__(self, label: str) -> T:
        return self.get(label)

    def __contains__(self, label: object) -> bool:
        self.load()
        return label in self._items

    def __iter__(self) -> Iterator[str]:
        self.load()
        return iter(self._items)

    def __len__(self) -> int:
        self.load()
        return len(self._items)
