"""Estimate structures: names, masks, and our regressors against the paper's (47)-(50) form."""

from __future__ import annotations

import pytest
import sympy as sp

from elsync.derive.proofs.closedloop import FOLLOWER_BLOCKS, LEADER_BLOCKS
from elsync.derive.regressors import structure as st


def test_names_and_typed_error() -> None:
    assert st.STRUCTURES == ("full", "masked") and st.DEFAULT == "full"
    assert st.check("masked") == "masked"
    for bad in ("Full", "diagonal", None, 3):
        with pytest.raises(st.UnknownStructureError) as err:
            st.check(bad)
        assert "known structures: full, masked" in str(err.value)


def test_masks_per_structure(derived) -> None:
    der = derived("spacecraft")
    fregs = der.follower_regressors()
    for blocks, regs in ((LEADER_BLOCKS, der.regressors), (FOLLOWER_BLOCKS, fregs)):
        full = st.masks("full", regs, blocks, 3)
        masked = st.masks("masked", regs, blocks, 3)
        for key, name in blocks:
            m = regs[name].m
            assert full[key] == sp.ones(3, m) if m else full[key].shape == (3, 0)
            assert masked[key] == regs[name].mask
            assert st.count(masked[key]) == m  # one adapted entry per column (Remark 7)
    sym = st.mask_symbols("C", 3, 6)
    assert sym.shape == (3, 6) and all(s.is_Symbol for s in sym)


def _paper_form(thetas: list[sp.Expr], E: list[sp.Matrix]) -> tuple[sp.Matrix, sp.Matrix]:
    """The paper's Theta* = [theta_1 I, ..., theta_P I], phi = [E_1; ...; E_P]."""
    n = E[0].rows
    Theta = sp.Matrix.hstack(*[t * sp.eye(n) for t in thetas])
    return Theta, sp.Matrix.vstack(*E)


def _check_columns(reg, Theta_p, phi_p, columns: list[int]) -> None:
    assert reg.m == len(columns)
    for j, k in enumerate(columns):
        assert sp.simplify(reg.Theta[:, j] - Theta_p[:, k]) == sp.zeros(3, 1), j
        assert sp.expand(reg.phi[j, :] - phi_p[k, :]) == sp.zeros(1, 3), j
    for k in set(range(phi_p.rows)) - set(columns):  # the paper's inert columns
        assert phi_p[k, :] == sp.zeros(1, 3), k


def test_spacecraft_regressors_are_the_papers_up_to_column_order(derived) -> None:
    """docs/derivation.md's column table, checked against (47)-(50) written from the spec."""
    der = derived("spacecraft")
    Jx, Jy, Jz = der.spec.parameters
    wx, wy, wz = der.spec.qd
    # (46)/(47): C = Jx E_x + Jy E_y + Jz E_z.
    Ex = sp.Matrix([[0, 0, 0], [0, 0, wx], [0, -wx, 0]])
    Ey = sp.Matrix([[0, 0, -wy], [0, 0, 0], [wy, 0, 0]])
    Ez = sp.Matrix([[0, wz, 0], [-wz, 0, 0], [0, 0, 0]])
    Theta_p, phi_p = _paper_form([Jx, Jy, Jz], [Ex, Ey, Ez])
    assert sp.expand(Theta_p * phi_p - der.dynamics.C) == sp.zeros(3, 3)
    _check_columns(der.regressors["C"], Theta_p, phi_p, [1, 2, 3, 5, 6, 7])
    M_p, phiM_p = _paper_form([Jx, Jy, Jz], [sp.diag(1, 0, 0), sp.diag(0, 1, 0), sp.diag(0, 0, 1)])
    _check_columns(der.regressors["M"], M_p, phiM_p, [0, 4, 8])  # diag(J): columns 0, 4, 8
    # (48), (50): M_j M_i^-1 C_i with the Gamma products.
    Jxi, Jyi, Jzi = der.leader.parameters
    Jxj, Jyj, Jzj = der.follower.parameters
    wxi, wyi, wzi = der.leader.qd
    G = [Jxj * Jzi / Jxi, Jxj * Jyi / Jxi, Jyj * Jzi / Jyi, Jxi * Jyj / Jyi, Jyi * Jzj / Jzi,
         Jxi * Jzj / Jzi]
    Z = sp.zeros(1, 3)
    rows = [(0, [0, wzi, 0]), (0, [0, 0, -wyi]), (1, [-wzi, 0, 0]), (1, [0, 0, wxi]),
            (2, [wyi, 0, 0]), (2, [0, -wxi, 0])]
    E = [sp.Matrix.vstack(*[sp.Matrix([v]) if r == row else Z for r in range(3)])
         for row, v in rows]
    Theta_p, phi_p = _paper_form(G, E)
    A, d = der.leader.inverse()
    target = der.follower.M * A / d * der.leader.C
    assert sp.simplify(Theta_p * phi_p - target) == sp.zeros(3, 3)
    _check_columns(der.regressors["M2M1C1"], Theta_p, phi_p, [3, 0, 10, 17, 7, 14])
