"""Theorems 1 and 2: Vdot + e^T Q e == 0, and each way it can fail."""

from __future__ import annotations

import sympy as sp

from derive import lyapunov
from derive.agent import agent
from derive.lagrange import dynamics
from derive.model import SystemSpec
from derive.regressor import Regressor, factorize


def test_spacecraft_theorems(derived) -> None:
    der = derived("spacecraft")
    assert der.checks["theorem_1"].holds is True
    assert der.checks["theorem_2"].holds is True
    inj = der.checks["theorem_1_with_injection"]
    assert inj.holds is False
    assert inj.parts["injection"].holds is False
    assert inj.parts["adaptation"].holds is True
    assert inj.parts["state_dependent_weights"].holds is True
    assert "2 e^T P B_m M^-1 u (proved)" in inj.parts["injection"].why
    # The residual is the cross term 2 e^T P B_m M^-1 u (u: the injected torques).
    res = inj.decision.residual
    u = sp.symbols("u_1:4", real=True)
    assert all(sp.diff(res, ui) != 0 for ui in u)
    assert sp.expand(res.xreplace({ui: 0 for ui in u})) == 0


def test_sibling_injection_breaks_theorem_2(derived) -> None:
    """A leader with several followers: each follower's V sees its siblings' injections."""
    for name in ("spacecraft", "pendulum"):
        check = derived(name).checks["theorem_2_with_sibling_injection"]
        assert check.holds is False
        assert check.parts["adaptation"].holds is True
        assert "-2 e^T P B_m M_i^-1 u (proved)" in check.parts["injection"].why


def test_pendulum_theorems(derived) -> None:
    der = derived("pendulum")
    assert der.checks["theorem_1"].holds is True
    assert der.checks["theorem_2"].holds is True
    assert der.checks["theorem_1_with_injection"].holds is False


def test_arm_theorem_names_state_dependent_weights(derived) -> None:
    der = derived("planar_arm2")
    t1 = der.checks["theorem_1"]
    assert t1.holds is False
    assert t1.parts["state_dependent_weights"].holds is False
    assert t1.parts["state_dependent_weights"].witness is not None
    # Cross-agent regressors do not exist: only Theorem 2's weight part is formed, and it fails.
    t2 = der.checks["theorem_2"]
    assert t2.holds is False and t2.parts["state_dependent_weights"].witness is not None
    assert der.checks["theorem_2_with_sibling_injection"].holds is None


def test_wrong_ideal_parameters_break_theorem_1(derived) -> None:
    der = derived("spacecraft")
    regs = dict(der.regressors)
    M = regs["M"]
    regs["M"] = Regressor(M.name, True, M.theta, sp.ImmutableMatrix(2 * M.Theta), M.phi, M.mask)
    out = lyapunov.theorem_1(der.own, {k: regs[k] for k in ("M", "C", "G")})
    assert out.decision.holds is False and out.parts["adaptation"].holds is False


def test_structure_mask_couples_through_non_diagonal_inertia() -> None:
    """Remark 7: with a full constant inertia the masked laws leave an adaptation residual."""
    w = sp.symbols("w_x w_y w_z", real=True)
    q = sp.symbols("a_x a_y a_z", real=True)
    Jxx, Jyy, Jzz, Jxy = sp.symbols("J_xx J_yy J_zz J_xy", positive=True)
    J = sp.Matrix([[Jxx, Jxy, 0], [Jxy, Jyy, 0], [0, 0, Jzz]])
    wv = sp.Matrix(w)
    spec = SystemSpec(
        "full",
        "test",
        "euler_poincare",
        q,
        w,
        (Jxx, Jyy, Jzz, Jxy),
        (wv.T * J * wv)[0, 0] / 2,
        {Jxx: 2, Jyy: 2, Jzz: 2, Jxy: sp.Rational(1, 2)},
    )
    dyn = dynamics(spec)
    a = agent(dyn, "")
    regs = {k: factorize(k, getattr(dyn, k), spec.parameters) for k in ("M", "C", "G")}
    out = lyapunov.theorem_1(a, regs)
    assert out.parts["state_dependent_weights"].holds is True
    assert out.parts["adaptation"].holds is False
