"""The checks ``regressor_M2M1``, ``regressor_M2M1C1``, ``regressor_M2M1G1`` of the regressors
formed by :mod:`derive.proofs.cross_form`: Theta* phi == M_j M_i^-1 Y_i (Y = I, C_i, G_i), decided
exactly without an inverse.

With Z = M_i^-1 Y_i from the construction as a certificate, M_i Z == Y_i and Theta* phi == M_j Z
are exact identities in the ring (denominators cleared; Theta* and phi converted from their SymPy
form, M_i, M_j, C_i, G_i from the dynamics): together they prove the claim (M_i is invertible).
When they do not hold, the claim is decided without Z: Theta* phi M_i == M_j, then
Theta*_Y phi_Y == (Theta* phi)_M2M1 Y_i, each in a fresh ring, with an exact witness at a rational
point when it fails (:func:`derive.exact.algebra.decide_matrix_zero`).
"""

from __future__ import annotations

from collections.abc import Callable

import sympy as sp

from ..exact.algebra import Decision, decide_matrix_zero
from ..exact.polynomial import BudgetExceeded, ExponentOverflow, Poly
from ..exact.ring import Ring
from ..mechanics.agent import Agent
from .cross_form import NAMES, Forms, matmul

PROOF_WORK = 40_000_000  # term products for one identity


def _identity(lhs: list[sp.MatrixBase], rhs: list[sp.MatrixBase], max_work: int) -> Decision:
    """prod(lhs) == prod(rhs) decided exactly: every entry of the difference is cleared in one
    fresh ring (a proof); when it does not vanish there, an exact witness at rational points
    (:func:`derive.exact.algebra.decide_matrix_zero`)."""
    if any(0 in M.shape for M in lhs + rhs):
        return decide_matrix_zero(_sympy_product(lhs) - _sympy_product(rhs))
    R = Ring(max_work)

    def product(ms: list[sp.MatrixBase]) -> list[list[Poly]]:
        P = [[R.conv(ms[0][r, c]) for c in range(ms[0].cols)] for r in range(ms[0].rows)]
        for M in ms[1:]:
            P = matmul(R, P, [[R.conv(M[r, c]) for c in range(M.cols)] for r in range(M.rows)])
        return P

    try:
        L, Q = product(lhs), product(rhs)
        if all(R.is_zero(a - b) for la, qa in zip(L, Q, strict=True)
               for a, b in zip(la, qa, strict=True)):
            return Decision(True, sp.ImmutableMatrix(sp.zeros(len(L), len(L[0]))))
    except BudgetExceeded as err:
        return Decision(None, None, why=f"identity over the work budget ({err})",
                        budget={"max_work": max_work, "reached": err.work})
    except (TypeError, ExponentOverflow):
        pass
    return decide_matrix_zero(_sympy_product(lhs) - _sympy_product(rhs))


def _sympy_product(ms: list[sp.MatrixBase]) -> sp.Matrix:
    out = sp.Matrix(ms[0])
    for M in ms[1:]:
        out = out * sp.Matrix(M)
    return out


def proofs(forms: Forms, leader: Agent, follower: Agent, max_work: int | None = None
           ) -> dict[str, Callable[[], Decision]]:
    """The checks ``regressor_<name>`` of :data:`NAMES`: Theta* phi == M_j M_i^-1 Y_i.

    Proved in the construction's ring with Z = M_i^-1 Y_i as a certificate: M_i Z == Y_i and
    Theta* phi == M_j Z (both exact identities, denominators cleared; Theta* and phi converted
    from their SymPy form, M_i, M_j, Y_i from the dynamics). When that does not prove it,
    decided without Z (:func:`_identity`: Theta* phi M_i == M_j, then Theta*_Y phi_Y ==
    (Theta* phi)_M2M1 Y_i), with an exact witness when it fails. A regressor without a form
    gives its reason (undecided, or fails). ``max_work``: per identity, default
    :data:`PROOF_WORK`."""
    regs = forms.regressors
    max_work = PROOF_WORK if max_work is None else max_work

    def certified(name: str) -> bool:
        if forms.ring is None or forms.Z is None or forms.Y is None:
            return False
        F, Z, Y, reg = forms.ring, forms.Z[name], forms.Y[name], regs[name]
        R = F.R
        R.work, R.max_work = 0, max_work

        def mat(M: sp.MatrixBase) -> list[list[Poly]]:
            return [[R.conv(M[r, c]) for c in range(M.cols)] for r in range(M.rows)]

        try:
            if not _equal(R, matmul(R, mat(leader.M), Z), mat(Y)):
                return False
            if reg.m == 0:
                lhs = [[R.zero()] * Y.cols for _ in range(Y.rows)]
            else:
                lhs = matmul(R, mat(reg.Theta), mat(reg.phi))
            return _equal(R, lhs, matmul(R, mat(follower.M), Z))
        except (BudgetExceeded, ExponentOverflow, TypeError):
            return False

    def run(name: str) -> Decision:
        for r in (regs[name], regs["M2M1"]):
            if not r.decided:
                return Decision(None, None, why=r.reason or "existence undecided")
            if not r.exists or r.phi is None:
                return Decision(False, None, why=r.reason or "no form")
        if certified(name):
            assert forms.Y is not None  # certified() needs the forms
            Y = forms.Y[name]
            return Decision(True, sp.ImmutableMatrix(sp.zeros(Y.rows, Y.cols)))
        base = regs["M2M1"]
        first = _identity([base.Theta, base.phi, leader.M], [follower.M], max_work)
        if name == "M2M1":
            return first
        if first.holds is not True:
            return Decision(first.holds, None, first.witness,
                            f"Theta* phi of M2M1 is not proved equal to M_j M_i^-1: {first.why}",
                            first.budget)
        r = regs[name]
        ys = forms.Y[name] if forms.Y is not None else None
        return _identity([r.Theta, r.phi], [base.Theta, base.phi, ys], max_work)

    def bind(k: str) -> Callable[[], Decision]:
        return lambda: run(k)

    return {k: bind(k) for k in NAMES}


def _equal(R: Ring, X: list[list[Poly]], Y: list[list[Poly]]) -> bool:
    """X == Y entrywise as functions (denominators cleared)."""
    return all(R.is_zero(a - b) for xa, ya in zip(X, Y, strict=True)
               for a, b in zip(xa, ya, strict=True))
