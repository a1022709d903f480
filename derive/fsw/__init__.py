"""Flight-software glue (issue 25): what an F' component, a cFS ECI application or a bare-metal
executive needs around the generated library, written from the library's ``layout.json``.

One interface shape (:mod:`.interface`: ports and messages, the parameter table with the ranges
the proofs need, telemetry, events, commands) feeds one framework-neutral core (``<sys>_fsw.h/.c``:
parameter validation with a CRC, the agent's statically allocated state, one tick) and one thin
wrapper per framework, all checked against one golden-vector suite (:mod:`.vectors`:
``<sys>_fsw_vectors.h``, the library's own step on this host). A framework is one module in
``derive/fsw/targets/`` (``NAME``, ``DESCRIPTION``, ``files(iface) -> {name: text}``) with its
templates in ``templates/fsw/``.
"""

from __future__ import annotations

import importlib
import pkgutil
from pathlib import Path
from types import ModuleType

from ..errors import ElsyncError
from .interface import Interface, interface

__all__ = ["Interface", "UnknownTargetError", "generate", "interface", "registry"]


class UnknownTargetError(ElsyncError):
    """No flight-software target of that name."""

    def __init__(self, name: str, known: list[str]) -> None:
        self.item = name
        super().__init__(f"unknown flight-software target {name!r}; known: {', '.join(known)}")


def registry() -> dict[str, ModuleType]:
    """Target name -> module, one per file of ``derive/fsw/targets/``."""
    pkg = importlib.import_module(f"{__name__}.targets")
    out = {}
    for m in pkgutil.iter_modules(pkg.__path__):
        mod = importlib.import_module(f"{pkg.__name__}.{m.name}")
        out[mod.NAME] = mod
    return dict(sorted(out.items()))


def generate(folder: Path, target: str) -> dict[str, str]:
    """The files of ``target`` for the library in ``folder`` (``generated/<system>``): name ->
    text, the core first, the golden-vector suite (:mod:`.vectors`) last. Nothing is written
    (the CLI publishes them); the suite compiles and runs the library's step on this host."""
    known = registry()
    if target not in known:
        raise UnknownTargetError(target, list(known))
    iface = interface(folder)
    from .core import context, core_files
    from .vectors import files as vector_files

    return {**core_files(iface), **known[target].files(iface),
            **vector_files(folder, iface, context(iface))}
