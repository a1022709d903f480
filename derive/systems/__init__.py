"""The registry of systems: one module per system in this package, SymPy objects only.

To add a system, copy ``pendulum.py`` to ``<name>.py`` and edit it; ``elsync systems`` lists it.
A module with the same contract may also live anywhere else and be given by its path
(``elsync derive path/to/my_arm.py``): the file name is the system name. A system module is
Python by design (the user's own code, executed when loaded); scenarios are data.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import pkgutil
import sys
import traceback
from pathlib import Path
from types import ModuleType

from ..errors import ElsyncError, SystemFileError, UnknownSystemError
from ..mechanics.model import SystemSpec, check_name, spec_from_module
from ..publish.provenance import Source

FOLDER = Path(__file__).resolve().parent


def names() -> list[str]:
    """The names of all systems in this package, sorted."""
    return sorted(m.name for m in pkgutil.iter_modules(__path__) if not m.name.startswith("_"))


def is_path(system: str) -> bool:
    """True when ``system`` names a file (it ends in ``.py`` or ``.urdf`` or holds a path
    separator)."""
    return system.endswith((".py", ".urdf")) or "/" in system or "\\" in system


def _failure(path: Path, err: BaseException) -> SystemFileError:
    """A typed error naming the file and line where importing ``path`` failed."""
    if isinstance(err, SyntaxError):
        where = Path(err.filename) if err.filename else path
        return SystemFileError(where, f"syntax error: {err.msg}", err.lineno)
    frames = [f for f in traceback.extract_tb(err.__traceback__)
              if Path(f.filename).resolve().parent == path.parent]
    where, line = (Path(frames[-1].filename), frames[-1].lineno) if frames else (path, None)
    what = f"{type(err).__name__}: {err}" if str(err) else type(err).__name__
    return SystemFileError(where, f"raised {what} while being imported", line)


def _import_file(name: str, path: Path) -> ModuleType:
    """Execute the module file ``path`` (its folder first on ``sys.path`` meanwhile)."""
    spec = importlib.util.spec_from_file_location(f"elsync_user_system_{name}", path)
    if spec is None or spec.loader is None:
        raise SystemFileError(path, "cannot be loaded as a Python module")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    sys.path.insert(0, str(path.parent))
    try:
        spec.loader.exec_module(module)
    except (Exception, SystemExit) as err:  # the user's code: any failure becomes a typed error
        sys.modules.pop(spec.name, None)
        raise _failure(path, err) from None
    finally:
        if sys.path and sys.path[0] == str(path.parent):
            sys.path.pop(0)
    return module


def resolve(system: str) -> tuple[SystemSpec, Source]:
    """The validated spec of ``system`` (a registered name or a module file) and its source.

    Raises:
        UnknownSystemError: not a module of this package (lists the known ones).
        SystemFileError: the file is missing, not a Python file, or fails to import (file, line).
        SystemNameError: the name (file name) cannot prefix C symbols or name a folder.
        SystemDefinitionError: the module lacks a field or a field is malformed.
    """
    if is_path(system):
        path = Path(system)
        if path.suffix not in (".py", ".urdf"):
            raise SystemFileError(path, "is not a Python file (*.py) or a URDF (*.urdf)")
        if not path.is_file():
            raise SystemFileError(path, "does not exist or is not a file")
        path = path.resolve()
        if path.suffix == ".urdf":  # data, never executed: its masses are the unknowns
            from ..mechanics import urdf

            spec = urdf.system(path, check_name(path.stem))
            return dataclasses.replace(spec, origin=path), Source(module=path)
        name = check_name(path.stem)
        spec = spec_from_module(name, _import_file(name, path))
        return dataclasses.replace(spec, origin=path), Source(module=path)
    known = names()
    if system not in known:
        check_name(system)
        raise UnknownSystemError(system, known)
    path = FOLDER / f"{system}.py"
    try:
        module = importlib.import_module(f"{__name__}.{system}")
    except (Exception, SystemExit) as err:  # the user's code: any failure becomes a typed error
        raise _failure(path, err) from None
    spec = dataclasses.replace(spec_from_module(system, module), origin=path)
    return spec, Source(module=path)


def load(system: str) -> SystemSpec:
    """The validated spec of ``system`` (a registered name or a module file); see
    :func:`resolve`."""
    return resolve(system)[0]


def scan() -> list[tuple[str, SystemSpec | ElsyncError]]:
    """Every registered system with its spec, or the typed error that loading it raised."""
    out: list[tuple[str, SystemSpec | ElsyncError]] = []
    for name in names():
        try:
            out.append((name, load(name)))
        except ElsyncError as err:
            out.append((name, err))
    return out
