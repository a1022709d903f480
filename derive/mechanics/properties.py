"""Structural properties of M and C: symmetry, positive definiteness, skew-symmetry of Mdot - 2C."""

from __future__ import annotations

import random

import symengine as se
import sympy as sp

from ..errors import NotPositiveDefiniteError
from ..exact.algebra import (
    Decision,
    Point,
    angles_of,
    decide_matrix_zero,
    from_symengine,
    has_symbolic_denominator,
    tidy,
)
from ..exact.determinant import Minors
from ..exact.ring import BudgetExceeded, ExponentOverflow, Ring
from .lagrange import Dynamics


def M_symmetric(dyn: Dynamics) -> Decision:
    """M - M^T == 0."""
    return decide_matrix_zero(dyn.M - dyn.M.T)


def Mdot(dyn: Dynamics) -> sp.Matrix:
    """dM/dt = sum_k dM/dq_k qdot_k with qdot = qd (also for Euler-Poincare, q' = omega)."""
    spec = dyn.spec
    symbols = dyn.M.free_symbols | set(spec.qd)
    out = sp.zeros(dyn.n, dyn.n)
    for r in range(dyn.n):
        for c in range(dyn.n):
            m = se.sympify(dyn.M[r, c])
            rate = sum((se.diff(m, se.sympify(qk)) * se.sympify(vk)
                        for qk, vk in zip(spec.q, spec.qd, strict=True)), se.Integer(0))
            out[r, c] = from_symengine(rate, symbols)
    return out


def skew_Mdot_minus_2C(dyn: Dynamics) -> Decision:
    """N = Mdot - 2C satisfies N + N^T == 0."""
    N = Mdot(dyn) - 2 * dyn.C
    return decide_matrix_zero(N + N.T)


def leading_minors(M: sp.MatrixBase) -> list[sp.Expr]:
    """The n leading principal minors of M (Sylvester's criterion), expanded: computed exactly
    in the ring (:mod:`derive.exact.determinant`, minors shared between sizes) for polynomial M,
    else by SymPy's Berkowitz."""
    R = Ring()
    try:
        N = [[R.conv(M[r, c]) for c in range(M.cols)] for r in range(M.rows)]
    except (TypeError, BudgetExceeded, ExponentOverflow):
        N = None
    if N is None or R.bases:
        return [tidy(M[:k, :k].det(method="berkowitz")) for k in range(1, M.rows + 1)]
    minors = Minors(R, N)
    return [R.expr(minors.minor(tuple(range(k)), tuple(range(k)))) for k in range(1, M.rows + 1)]


def M_positive_definite(dyn: Dynamics, samples: int = 64, seed: int = 7) -> Decision:
    """Decide M > 0 for all positive parameters and all q by Sylvester's criterion.

    holds True when every leading minor is positive by the symbols' assumptions; None (with why)
    when that cannot be decided (a minor is not sign-definite for all parameters, or M is too large
    for symbolic minors). Either way M must be positive definite at the nominal parameters on
    ``samples`` random configurations (exact rational evaluation).

    Raises:
        NotPositiveDefiniteError: a minor is non-positive by assumptions or at the nominal values.
    """
    spec = dyn.spec
    rational = any(has_symbolic_denominator(e) for e in dyn.M)
    small = sp.count_ops(dyn.M) <= 2000 and not rational
    minors = leading_minors(dyn.M) if small else []
    for k, minor in enumerate(minors, start=1):
        if minor.is_positive is False or minor.is_zero:
            raise NotPositiveDefiniteError(spec.name, f"leading minor {k}", f"{minor} <= 0")
    rng = random.Random(seed)
    M0 = dyn.M.xreplace(dict(spec.nominal))
    for _ in range(samples if M0.free_symbols else 1):
        point = Point(M0.free_symbols, angles_of(M0), rng)
        Mv = sp.Matrix(point.evaluate(M0))
        for k in range(1, dyn.n + 1):
            value = Mv[:k, :k].det(method="bareiss")  # exact rational
            if not value > 0:
                values = ", ".join(f"{p}={v}" for p, v in spec.nominal.items())
                raise NotPositiveDefiniteError(
                    spec.name,
                    f"leading minor {k} at the nominal parameters ({values})",
                    f"= {value} at {point.values or point.circle}",
                )
    undecided = [k for k, m in enumerate(minors, start=1) if m.is_positive is not True]
    residual = sp.ImmutableMatrix([minors]) if minors else None
    checked = f"positive definite at the nominal parameters on {samples} random configurations"
    if not small:
        what = "M rational in q" if rational else "M too large"
        return Decision(None, None, why=f"{what}: symbolic minors not attempted; {checked}")
    if not undecided:
        return Decision(True, residual, why="all leading minors positive for positive parameters")
    return Decision(
        None,
        residual,
        why=f"leading minor(s) {undecided} not sign-definite from positive parameters alone; "
        f"{checked}",
    )
