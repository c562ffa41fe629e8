"""Neighbour parts: which j count as neighbours n_ij of i (docs/model-variants.md).

Every module of this package is imported on first use of the registry and registers its part
with :data:`delay_vicsek_ros.engine.parts.NEIGHBOURS`; a new neighbour part is a new module here.
"""
import importlib
import pkgutil

for _m in sorted(m.name for m in pkgutil.iter_modules(__path__)):
    importlib.import_module(f"{__name__}.{_m}")
