"""Scenario ``[[agents]]`` parameters: a list in layout order, a table by name (every base
parameter, or for a system written in physical parameters every physical one, mapped through the
layout's base-parameter map, :mod:`runtime.physical`), or ``inertia`` for a system with
M = diag(p). Each problem is a typed error naming the key (used by :mod:`runtime.scenario`)."""

from __future__ import annotations

import numpy as np

from . import fields as F
from .errors import InertiaError, ParameterError, VectorLengthError
from .system import SystemInfo


def agent_params(sc: str, sysi: SystemInfo, a: dict, item: str) -> np.ndarray:
    """The true plant parameters (len(sysi.params),) of one ``[[agents]]`` entry ``a``
    (``item`` names it in errors): ``params`` as a list in layout order or a table by name
    (every base parameter, or every physical one), or ``inertia`` for M = diag(p)."""
    n, names = sysi.n, sysi.params
    if ("inertia" in a) == ("params" in a):
        raise ParameterError(sc, item, "give exactly one of 'inertia' or 'params'")
    if "params" in a:
        v = a["params"]
        if isinstance(v, dict):
            return params_table(sc, sysi, v, f"{item}.params")
        if not isinstance(v, list):
            raise ParameterError(sc, f"{item}.params", f"a table {{{', '.join(names)}}} or a "
                                 f"list in that order, got {F.short(v)}")
        return F.vec(sc, f"{item}.params", v, len(names))
    if not sysi.diag_inertia:
        raise ParameterError(sc, f"{item}.inertia", f"system {sysi.name!r} has M != diag(p); "
                             f"use 'params' ({', '.join(names)})")
    J = a["inertia"]
    if isinstance(J, list) and J and all(isinstance(r, list) for r in J):
        if len(J) != n or any(len(r) != n for r in J):
            raise VectorLengthError(sc, f"{item}.inertia", f"expected a {n} x {n} matrix")
        M = np.array([[F.num(sc, f"{item}.inertia", x) for x in r] for r in J])
    else:
        M = np.diag(F.vec(sc, f"{item}.inertia", J, n))
    if not np.array_equal(M, M.T):
        raise InertiaError(sc, f"{item}.inertia", "not symmetric")
    if not positive_definite(M):
        raise InertiaError(sc, f"{item}.inertia", "not positive definite")
    if np.count_nonzero(M - np.diag(np.diag(M))):
        raise InertiaError(sc, f"{item}.inertia",
                           f"system {sysi.name!r} models a diagonal inertia (principal axes)")
    return np.diag(M).copy()


def params_table(sc: str, sysi: SystemInfo, v: dict, item: str) -> np.ndarray:
    """Parameters by name: every base parameter, or (for a system written in physical
    parameters) every physical one, mapped to base values through the layout's map."""
    names, phys = sysi.params, sysi.physical
    physical = phys.physical if phys is not None else ()
    F.table(sc, item, v, set(names) | set(physical))
    given_phys = [k for k in physical if k in v]
    if not given_phys:
        missing = [k for k in names if k not in v]
        if missing:
            extra = f"; or every physical one: {', '.join(physical)}" if physical else ""
            raise ParameterError(sc, f"{item}.{missing[0]}",
                                 f"required (parameters: {', '.join(names)}{extra})")
        return np.array([F.num(sc, f"{item}.{k}", v[k]) for k in names])
    given_base = [k for k in names if k in v]
    if given_base:
        raise ParameterError(sc, f"{item}.{given_base[0]}",
                             f"is a base parameter but {given_phys[0]} is physical: give every "
                             f"base parameter ({', '.join(names)}) or every physical one "
                             f"({', '.join(physical)}), not both")
    missing = [k for k in physical if k not in v]
    if missing:
        raise ParameterError(sc, f"{item}.{missing[0]}",
                             f"required: physical parameters are given all at once "
                             f"({', '.join(physical)})")
    values = np.array([F.num(sc, f"{item}.{k}", v[k]) for k in physical])
    assert phys is not None  # physical names exist only with a map
    try:
        return phys.to_base(values)
    except (ValueError, ZeroDivisionError, OverflowError) as exc:
        raise ParameterError(sc, item, f"cannot map to base parameters: {exc}") from None


def positive_definite(M: np.ndarray) -> bool:
    """M (n x n) finite with finite eigenvalues, all > 0."""
    if not np.all(np.isfinite(M)):
        return False
    try:
        ev = np.linalg.eigvalsh(M)
    except np.linalg.LinAlgError:
        return False
    return bool(np.all(np.isfinite(ev)) and ev.min() > 0)
