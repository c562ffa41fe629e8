"""Delay parts: per-particle delay distributions and memory kernels (docs/model-variants.md).

Every module of this package is imported on first use of the registry and registers its part
with DELAY_DISTRIBUTIONS or MEMORY_KERNELS; a new distribution or kernel is a new module here.
"""
import importlib
import pkgutil

for _m in sorted(m.name for m in pkgutil.iter_modules(__path__)):
    importlib.import_module(f"{__name__}.{_m}")
