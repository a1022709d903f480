"""Exact determinants, adjugates and fraction-free inverses in the ring
(derive/exact/determinant.py, derive.exact.algebra.inverse): against SymPy's Berkowitz, and M A = d
I proved exactly."""

from __future__ import annotations

import random

import pytest
import sympy as sp

from elsync.derive import systems
from elsync.derive.exact.algebra import inverse
from elsync.derive.exact.determinant import Minors, _ring_inverse, _sympy_inverse
from elsync.derive.exact.ring import Ring
from elsync.derive.mechanics.agent import agent
from elsync.derive.mechanics.lagrange import dynamics
from elsync.derive.mechanics.model import spec_from_fields
from elsync.derive.systems._planar_arm import planar_arm_physical

x, y, z = sp.symbols("x y z", real=True)


def _random_matrix(rng: random.Random, n: int) -> sp.Matrix:
    def entry() -> sp.Expr:
        return sp.Add(*[sp.Rational(rng.randint(-5, 5), rng.randint(1, 3))
                        * x ** rng.randint(0, 2) * sp.cos(y) ** rng.randint(0, 1)
                        * z ** rng.randint(0, 1) for _ in range(3)])

    return sp.Matrix(n, n, lambda r, c: entry())


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_det_and_adjugate_match_sympy(n: int) -> None:
    rng = random.Random(n)
    N = _random_matrix(rng, n)
    R = Ring()
    minors = Minors(R, [[R.conv(N[r, c]) for c in range(n)] for r in range(n)])
    assert sp.expand(R.expr(minors.det()) - N.det(method="berkowitz")) == 0
    adj = sp.Matrix([[R.expr(p) for p in row] for row in minors.adjugate()])
    assert sp.expand(adj - N.adjugate(method="berkowitz")) == sp.zeros(n, n)


def _spec(name: str):
    if name.startswith("arm"):
        return spec_from_fields(name, DESCRIPTION="test", KIND="lagrangian",
                                **planar_arm_physical(int(name[3:])))
    return systems.load(name)


@pytest.mark.parametrize(
    "name", ["spacecraft", "pendulum", "spacecraft_full", "planar_arm2", "planar_arm3", "arm4"]
)
def test_ring_inverse_is_sympys_term_for_term(name: str) -> None:
    """Polynomial M: the same A and d expressions as SymPy's cancel + Berkowitz (srepr)."""
    M = agent(dynamics(_spec(name)), "i").M
    A1, d1 = _ring_inverse(M)
    A0, d0 = _sympy_inverse(M)
    assert sp.srepr(d1) == sp.srepr(d0)
    assert sp.srepr(A1) == sp.srepr(A0)


def test_rational_inverse_is_exact() -> None:
    """MRP (rational M): M A = d I exactly (ring identity with denominators cleared), and d is
    SymPy's factored determinant of the cleared matrix."""
    M = agent(dynamics(systems.load("spacecraft_mrp")), "i").M
    A, d = inverse(M)
    _, d0 = _sympy_inverse(M)
    assert sp.srepr(d) == sp.srepr(d0)
    R = Ring()
    E = M * A - d * sp.eye(3)
    assert all(R.is_zero(R.conv(e)) for e in E)
    # and the identity is not vacuous: a perturbed A fails it
    assert not R.is_zero(R.conv((M * (A + sp.eye(3)) - d * sp.eye(3))[0, 0]))


@pytest.mark.parametrize("name", ["spacecraft_full", "planar_arm2", "planar_arm3", "arm4"])
def test_leading_minors_are_sympys_term_for_term(name: str) -> None:
    """Sylvester's minors from the ring equal SymPy's expanded Berkowitz minors (srepr)."""
    from elsync.derive.exact.algebra import tidy
    from elsync.derive.mechanics.properties import leading_minors

    M = dynamics(_spec(name)).M
    ours = leading_minors(M)
    ref = [tidy(M[:k, :k].det(method="berkowitz")) for k in range(1, M.rows + 1)]
    assert [sp.srepr(a) for a in ours] == [sp.srepr(b) for b in ref]
