"""The system specification a `derive/systems/<name>.py` module provides, and its validation.

A system module defines plain SymPy objects at module level:

- ``DESCRIPTION``: one line of text.
- ``KIND``: ``"lagrangian"`` (holonomic, L(q, qd; p)) or ``"euler_poincare"`` (rigid body on
  SO(3) with body rates qd = omega taken as the generalized velocity, as in the paper).
- ``q``, ``qd``: tuples of n SymPy symbols (coordinates in rad or m, velocities in rad/s or m/s).
- ``parameters``: tuple of the unknown constant parameters p (SymPy symbols).
- ``lagrangian``: L, a SymPy expression, linear in ``parameters`` (J).
- ``nominal``: dict parameter -> number, a physically valid parameter set (SI units) used for
  numeric cross-checks and as the default truth in simulation.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType
from typing import Literal

import sympy as sp

from .errors import SystemDefinitionError

Kind = Literal["lagrangian", "euler_poincare"]
REQUIRED_FIELDS = ("DESCRIPTION", "q", "qd", "parameters", "lagrangian", "nominal")


@dataclass(frozen=True)
class SystemSpec:
    """A validated system definition (only SymPy objects, no derived quantities).

    Attributes:
        name: system name, a C identifier (it prefixes every generated C symbol).
        description: one line.
        kind: "lagrangian" or "euler_poincare".
        q: n generalized coordinates.
        qd: n generalized velocities (body rates for euler_poincare).
        parameters: p unknown constant parameters.
        lagrangian: L(q, qd; p).
        nominal: a valid numeric value for every parameter (SI units).
    """

    name: str
    description: str
    kind: Kind
    q: tuple[sp.Symbol, ...]
    qd: tuple[sp.Symbol, ...]
    parameters: tuple[sp.Symbol, ...]
    lagrangian: sp.Expr
    nominal: dict[sp.Symbol, sp.Rational]

    @property
    def n(self) -> int:
        """Number of degrees of freedom."""
        return len(self.q)


def _symbols(name: str, field: str, value: object) -> tuple[sp.Symbol, ...]:
    if not isinstance(value, (tuple, list)) or not value:
        raise SystemDefinitionError(name, field, "must be a non-empty tuple of SymPy symbols")
    for item in value:
        if not isinstance(item, sp.Symbol):
            raise SystemDefinitionError(name, field, f"holds {item!r}, which is not a SymPy Symbol")
    if len(set(value)) != len(value):
        raise SystemDefinitionError(name, field, "repeats a symbol")
    return tuple(value)


def spec_from_module(name: str, module: ModuleType) -> SystemSpec:
    """Validate a system module and return its :class:`SystemSpec`.

    Raises:
        SystemDefinitionError: naming the first missing or malformed field.
    """
    if not name.isidentifier() or name != name.lower():
        raise SystemDefinitionError(name, "name", "must be a lower-case C identifier")
    for field in REQUIRED_FIELDS:
        if not hasattr(module, field):
            raise SystemDefinitionError(name, field, "is missing")
    kind = getattr(module, "KIND", "lagrangian")
    if kind not in ("lagrangian", "euler_poincare"):
        raise SystemDefinitionError(
            name, "KIND", f"is {kind!r}, not 'lagrangian' or 'euler_poincare'"
        )
    q = _symbols(name, "q", module.q)
    qd = _symbols(name, "qd", module.qd)
    params = _symbols(name, "parameters", module.parameters)
    if len(q) != len(qd):
        raise SystemDefinitionError(name, "qd", f"has {len(qd)} symbols but q has {len(q)}")
    if set(q) & set(qd) or (set(q) | set(qd)) & set(params):
        raise SystemDefinitionError(name, "parameters", "shares symbols with q or qd")
    if kind == "euler_poincare" and len(q) != 3:
        raise SystemDefinitionError(name, "q", "must have 3 entries for an euler_poincare system")
    lag = module.lagrangian
    if not isinstance(lag, sp.Expr):
        raise SystemDefinitionError(name, "lagrangian", "must be a SymPy expression")
    stray = lag.free_symbols - set(q) - set(qd) - set(params)
    if stray:
        names = ", ".join(sorted(str(s) for s in stray))
        raise SystemDefinitionError(name, "lagrangian", f"uses undeclared symbols: {names}")
    if kind == "euler_poincare" and lag.free_symbols & set(q):
        raise SystemDefinitionError(
            name, "lagrangian", "of an euler_poincare system must not depend on q"
        )
    nominal = module.nominal
    if not isinstance(nominal, dict):
        raise SystemDefinitionError(name, "nominal", "must be a dict parameter -> number")
    missing = [str(p) for p in params if p not in nominal]
    if missing:
        raise SystemDefinitionError(name, "nominal", f"lacks a value for {', '.join(missing)}")
    values: dict[sp.Symbol, sp.Rational] = {}
    for p in params:
        v = sp.nsimplify(nominal[p], rational=True)
        if not v.is_real or not v.is_finite:
            raise SystemDefinitionError(
                name, "nominal", f"value of {p} is not a finite real number"
            )
        values[p] = v
    description = module.DESCRIPTION
    if not isinstance(description, str):
        raise SystemDefinitionError(name, "DESCRIPTION", "must be a string")
    return SystemSpec(name, description, kind, q, qd, params, lag, values)
