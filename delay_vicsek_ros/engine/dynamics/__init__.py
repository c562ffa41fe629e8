"""Dynamics parts: how h(t+1), r(t+1) follow from h(t) and the neighbour term.

Every module of this package is imported on first use of the registry and registers its part
with :data:`delay_vicsek_ros.engine.parts.DYNAMICS`; a new dynamics part is a new module here.
"""
import importlib
import pkgutil

for _m in sorted(m.name for m in pkgutil.iter_modules(__path__)):
    importlib.import_module(f"{__name__}.{_m}")
