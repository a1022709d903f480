"""Euler-Lagrange dynamics M(q) qdd + C(q, qd) qd + G(q) = tau from a system's Lagrangian.

Holonomic systems: M = d^2 L / d qd^2, C from Christoffel symbols of the first kind (so that
Mdot - 2C is skew-symmetric), G = -dL/dq at qd = 0. Euler-Poincare systems on SO(3) with body
rates omega = qd: d/dt(dL/domega) + omega x dL/domega = tau, so M = d^2 L/d omega^2 (constant),
C = -[M omega]x (C omega = omega x M omega, skew-symmetric), G = 0, and q' = omega.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import symengine as se
import sympy as sp
from sympy import QQ
from sympy.polys.rings import ring

from ..errors import NotLinearInParametersError, SystemDefinitionError
from ..exact.algebra import expand, from_symengine, tidy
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
    by_name = {p.name: p for p in params}
    L = se.expand(se.sympify(spec.lagrangian))
    for term in L.args if isinstance(L, se.Add) else (L,):
        used = {by_name[s.name] for s in term.free_symbols if s.name in by_name}
        if not used:
            continue
        if len(used) > 1:
            bad = from_symengine(term, spec.lagrangian.free_symbols)
            raise NotLinearInParametersError(spec.name, bad, f"multiplies {len(used)} parameters")
        (p,) = used
        if {s.name for s in se.diff(term, se.Symbol(p.name)).free_symbols} & set(by_name):
            bad = from_symengine(term, spec.lagrangian.free_symbols)
            raise NotLinearInParametersError(spec.name, bad, f"is not linear in {p}")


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


def _rational(L: sp.Expr, spec: SystemSpec) -> tuple[sp.Matrix, sp.Matrix, sp.Matrix] | None:
    """M, C, G of a rational Lagrangian without sin/cos, L = N / D with D free of qd, computed
    in the sparse polynomial ring QQ[q, qd, p]: M = N_qdqd / D, C and G by the quotient rule
    over D^2, then each entry reduced by the irreducible factors of D (so num/den is in lowest
    terms). Entries: expanded numerator over the factored denominator. None when L is not of
    that form (the general path then handles it or names the problem)."""
    if L.atoms(sp.Function) or any(
        not p.exp.is_Integer for p in L.atoms(sp.Pow) if p.base.free_symbols
    ):
        return None
    gens = spec.q + spec.qd + spec.parameters
    R = ring(gens, QQ)[0]
    g = dict(zip(gens, R.gens, strict=True))
    num, den = sp.fraction(sp.together(L))
    N, D = R.from_expr(num), R.from_expr(den)
    n = spec.n
    qd = [g[v] for v in spec.qd]
    q = [g[v] for v in spec.q]
    if any(D.diff(v) != 0 for v in qd):
        return None
    NM = [[N.diff(qd[i]).diff(qd[j]) for j in range(n)] for i in range(n)]
    N0 = N
    for v in qd:
        N0 = N0.subs(v, 0)
    kinetic = sum((NM[i][j] * qd[i] * qd[j] for i in range(n) for j in range(n)), R.zero)
    if any(NM[i][j].diff(v) != 0 for i in range(n) for j in range(n) for v in qd):
        return None
    if N * 2 - kinetic - N0 * 2 != 0:
        return None
    dD = [D.diff(v) for v in q]
    dN = [[[NM[k][j].diff(q[i]) for j in range(n)] for k in range(n)] for i in range(n)]
    # d(N_kj / D)/dq_i = (dN_kj D - N_kj dD_i) / D^2
    def dM(i: int, k: int, j: int) -> Any:
        return dN[i][k][j] * D - NM[k][j] * dD[i]

    PC = [
        [
            sum(((dM(i, k, j) + dM(j, k, i) - dM(k, i, j)) * qd[i] for i in range(n)), R.zero)
            for j in range(n)
        ]
        for k in range(n)
    ]
    PG = [-(N0.diff(q[i]) * D - N0 * dD[i]) for i in range(n)]
    content, factors = D.factor_list()
    bases = [(b, k) for b, k in factors]

    def present(P: Any, power: int, scale: sp.Rational) -> sp.Expr:
        """P / (scale * D^power) in lowest terms."""
        if P == 0:
            return sp.Integer(0)
        den = sp.Integer(1)
        for b, k in bases:
            left = k * power
            while left:
                quotient, remainder = P.div(b)
                if remainder != 0:
                    break
                P, left = quotient, left - 1
            den *= b.as_expr() ** left
        return P.as_expr() / (scale * sp.Rational(content) ** power * den)

    M = sp.Matrix(n, n, lambda i, j: present(NM[i][j], 1, sp.Integer(1)))
    C = sp.Matrix(n, n, lambda k, j: present(PC[k][j], 2, sp.Integer(2)))
    G = sp.Matrix(n, 1, lambda i, _: present(PG[i], 2, sp.Integer(1)))
    return M, C, G


def trig_powers_reduced(L: sp.Expr) -> sp.Expr:
    """``L`` with every power cos(x)^k, k >= 2, of its expansion written cos(x)^(k mod 2)
    (1 - sin(x)^2)^(k div 2) and expanded again: the same function, in which sin^2 + cos^2 = 1
    has been used (a normal form for polynomials in sin/cos of independent angles). A chain's
    kinetic energy from rotation matrices (a URDF, issue 23) holds sums such as
    sin(q1)^2 cos(q2)^2 + cos(q1)^2 cos(q2)^2 = cos(q2)^2: unreduced, M of a yaw-pitch arm
    depends on the yaw angle and every proof works on the spurious terms (the explicit
    inverse's normal form of Proposition 2 as printed took minutes). ``L`` itself is returned
    when its expansion has no such power (every shipped system: their derivations unchanged)."""
    if not L.has(sp.cos):
        return L  # no cosine at all (a rational Lagrangian): nothing to expand
    e = expand(L)
    powers = {p for p in e.atoms(sp.Pow)
              if isinstance(p.base, sp.cos) and p.exp.is_Integer and p.exp >= 2}
    if not powers:
        return L
    s = {p: p.base ** (int(p.exp) % 2) * (1 - sp.sin(p.base.args[0]) ** 2) ** (int(p.exp) // 2)
         for p in powers}
    return expand(e.xreplace(s))


def dynamics(spec: SystemSpec) -> Dynamics:
    """Derive M, C, G from ``spec.lagrangian``.

    Raises:
        NotLinearInParametersError: L is not linear in ``spec.parameters``.
        SystemDefinitionError: L is not of the form 1/2 qd^T M(q) qd - V(q).
    """
    check_linear_in_parameters(spec)
    L, q, qd = spec.lagrangian, spec.q, spec.qd
    if spec.kind == "lagrangian":
        L = trig_powers_reduced(L)
        fast = _rational(L, spec)
        if fast is not None:
            return Dynamics(spec, *(sp.ImmutableMatrix(X) for X in fast))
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
