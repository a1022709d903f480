"""A user's linear parameters made minimal on request (``elsync derive SYSTEM --regroup``).

A system module may give ``parameters`` that enter L linearly but that L cannot tell apart (the
2-link arm's I_1 + 2 h_1 - 4 m_2: :func:`derive.regressors.base_parameters.identifiability`
finds the directions). Without the option the derivation goes on with them and warns; with it
the given parameters are treated as physical parameters and regrouped into base parameters
``theta_1 .. theta_r`` (r = the rank; :func:`derive.regressors.base_parameters.regroup`), exactly
as a module written with ``physical_parameters`` would be: ``SystemSpec.physical`` keeps the
map, the report prints it, layout.json carries it and the runtime maps an agent's values of the
given parameters to base values. Identifiable parameters are kept as given (nothing to regroup).

>>> import sympy as sp
>>> from elsync.derive.mechanics.model import SystemSpec
>>> q, qd, a, b = sp.symbols("q qd a b", real=True)
>>> spec = SystemSpec("toy", "", "lagrangian", (q,), (qd,), (a, b), (a + b) * qd**2 / 2,
...                   {a: sp.Integer(1), b: sp.Integer(2)})
>>> out = regrouped(spec)
>>> [str(p) for p in out.parameters], out.nominal
(['theta_1'], {theta_1: 3})
>>> regrouped(out) is out
True
"""

from __future__ import annotations

import dataclasses

from ..errors import SystemDefinitionError
from ..regressors.base_parameters import identifiability, regroup
from .model import SystemSpec

__all__ = ["regrouped"]


def regrouped(spec: SystemSpec) -> SystemSpec:
    """``spec`` with its parameters regrouped into base parameters when they are not
    identifiable; ``spec`` itself when they are (or when it already is a regrouping).

    Raises:
        SystemDefinitionError: a given parameter is named like a base parameter (``theta_k``).
        NotLinearInParametersError: L is not linear in the parameters (names the term).
    """
    if spec.physical is not None:
        return spec
    idf = identifiability(spec.lagrangian, spec.parameters)
    if idf.rank == len(spec.parameters):
        return spec
    bp = regroup(spec.name, spec.lagrangian, spec.parameters)
    clash = sorted({str(b) for b in bp.base} & {str(p) for p in spec.parameters})
    if clash:
        raise SystemDefinitionError(spec.name, "parameters", f"{clash[0]} is also the name of a "
                                    "base parameter (theta_1, theta_2, ...): rename it to "
                                    "--regroup")
    bp = dataclasses.replace(bp, nominal=dict(spec.nominal))
    return dataclasses.replace(spec, parameters=bp.base, lagrangian=bp.lagrangian,
                               nominal=bp.to_base(spec.nominal), physical=bp)
