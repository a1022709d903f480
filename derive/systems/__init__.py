"""The registry of systems: one module per system in this package, SymPy objects only.

To add a system, copy ``pendulum.py`` to ``<name>.py`` and edit it; ``elsync systems`` lists it.
"""

from __future__ import annotations

import importlib
import pkgutil

from ..errors import UnknownSystemError
from ..model import SystemSpec, spec_from_module


def names() -> list[str]:
    """The names of all systems in this package, sorted."""
    return sorted(m.name for m in pkgutil.iter_modules(__path__) if not m.name.startswith("_"))


def load(name: str) -> SystemSpec:
    """Import ``derive.systems.<name>`` and validate it.

    Raises:
        UnknownSystemError: the name is not a module of this package (lists the known ones).
        SystemDefinitionError: the module lacks a field or a field is malformed.
    """
    known = names()
    if name not in known:
        raise UnknownSystemError(name, known)
    module = importlib.import_module(f"{__name__}.{name}")
    return spec_from_module(name, module)
