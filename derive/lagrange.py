"""Euler-Lagrange dynamics M(q) qdd + C(q, qd) qd + G(q) = tau from a system's Lagrangian.

Holonomic systems: M = d^2 L / d qd^2, C from Christoffel symbols of the first kind (so that
Mdot - 2C is skew-symmetric), G = -dL/dq at qd = 0. Euler-Poincare systems on SO(3) with body
rates omega = qd: d/dt(dL/domega) + omega x dL/domega = tau, so M = d^2 L/d omega^2 (constant),
C = -[M omega]x (C omega = omega x M omega, skew-symmetric), G = 0, and q' = omega.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .algebra import tidy
from .errors import NotLinearInParametersError, SystemDefinitionError
from .model import SystemSpec


@dataclass(frozen=True)
class Dynamics:
    """M (n x n, kg m^2 or kg), C (n x n), G (n x 1, N m or N) of one system, in its own symbols."""

    spec: SystemSpec
    M: sp.ImmutableMatrix
    C: sp.ImmutableMatrix
    G: sp.ImmutableMatrix

    @property
    def n(self) -> int:
        """Degrees of freedom."""
        return self.spec.n

    @property
    def M_constant(self) -> bool:
        """True when M does not depend on q (then the Lyapunov weights are constant)."""
        return not (self.M.free_symbols & set(self.spec.q))


def check_linear_in_parameters(spec: SystemSpec) -> None:
    """Raise :class:`NotLinearInParametersError` naming the first term of L not linear in p."""
    params = set(spec.parameters)
    for term in sp.Add.make_args(sp.expand(spec.lagrangian)):
        used = term.free_symbols & params
        if not used:
            continue
        if len(used) > 1:
            raise NotLinearInParametersError(spec.name, term, f"multiplies {len(used)} parameters")
        (p,) = used
        if sp.diff(term, p).free_symbols & params:
            raise NotLinearInParametersError(spec.name, term, f"is not linear in {p}")


def _skew(v: sp.Matrix) -> sp.Matrix:
    return sp.Matrix([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def christoffel(M: sp.Matrix, q: tuple[sp.Symbol, ...], qd: tuple[sp.Symbol, ...]) -> sp.Matrix:
    """C[k, j] = sum_i 1/2 (dM_kj/dq_i + dM_ki/dq_j - dM_ij/dq_k) qd_i."""
    n = len(q)
    dM = [M.diff(qi) for qi in q]
    C = sp.zeros(n, n)
    for k in range(n):
        for j in range(n):
            C[k, j] = tidy(
                sum((dM[i][k, j] + dM[j][k, i] - dM[k][i, j]) * qd[i] / 2 for i in range(n))
            )
    return C


def dynamics(spec: SystemSpec) -> Dynamics:
    """Derive M, C, G from ``spec.lagrangian``.

    Raises:
        NotLinearInParametersError: L is not linear in ``spec.parameters``.
        SystemDefinitionError: L is not of the form 1/2 qd^T M(q) qd - V(q).
    """
    check_linear_in_parameters(spec)
    L, q, qd = spec.lagrangian, spec.q, spec.qd
    M = sp.hessian(L, qd).applyfunc(tidy)
    if M.free_symbols & set(qd):
        raise SystemDefinitionError(
            spec.name, "lagrangian", "is not quadratic in qd (M depends on qd)"
        )
    at_rest = L.subs({v: 0 for v in qd})
    qdv = sp.Matrix(qd)
    rest = tidy(L - (qdv.T * M * qdv)[0, 0] / 2 - at_rest)
    if rest != 0:
        raise SystemDefinitionError(
            spec.name, "lagrangian", f"has terms linear in qd (gyroscopic): {rest}"
        )
    if spec.kind == "euler_poincare":
        if M.free_symbols & set(q):
            raise SystemDefinitionError(spec.name, "lagrangian", "inertia must not depend on q")
        if at_rest != 0:
            raise SystemDefinitionError(spec.name, "lagrangian", "must have no potential energy")
        C = (-_skew(M * qdv)).applyfunc(tidy)
        G = sp.zeros(spec.n, 1)
    else:
        C = christoffel(M, q, qd)
        G = sp.Matrix([tidy(-sp.diff(at_rest, qi)) for qi in q])
    return Dynamics(spec, sp.ImmutableMatrix(M), sp.ImmutableMatrix(C), sp.ImmutableMatrix(G))
