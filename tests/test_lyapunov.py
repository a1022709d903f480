"""Theorems 1 and 2: Vdot + e^T Q e == 0, and each way it can fail."""

from __future__ import annotations

import pytest
import sympy as sp

from elsync.derive import systems
from elsync.derive.mechanics.agent import agent
from elsync.derive.mechanics.lagrange import dynamics
from elsync.derive.mechanics.model import SystemSpec
from elsync.derive.proofs import lyapunov
from elsync.derive.regressors.regressor import Regressor, factorize
from elsync.derive.regressors.structure import UnknownStructureError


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


def _full_inertia_spacecraft() -> SystemSpec:
    """The spacecraft with a constant full symmetric inertia (6 parameters)."""
    if "spacecraft_full" in systems.names():  # the registered system, once it exists
        return systems.load("spacecraft_full")
    w = sp.symbols("omega_x omega_y omega_z", real=True)
    q = sp.symbols("phi theta psi", real=True)
    Jxx, Jyy, Jzz, Jxy, Jxz, Jyz = p = sp.symbols("J_xx J_yy J_zz J_xy J_xz J_yz", positive=True)
    J = sp.Matrix([[Jxx, Jxy, Jxz], [Jxy, Jyy, Jyz], [Jxz, Jyz, Jzz]])
    wv = sp.Matrix(w)
    nominal = {Jxx: 2, Jyy: 2, Jzz: 2, Jxy: sp.Rational(1, 2), Jxz: sp.Rational(1, 3),
               Jyz: sp.Rational(1, 5)}
    return SystemSpec("spacecraft_full", "test", "euler_poincare", q, w, p,
                      (wv.T * J * wv)[0, 0] / 2, nominal)


def test_structure_decides_theorem_1_for_non_diagonal_inertia() -> None:
    """Remark 7: with a constant non-diagonal inertia the full estimates keep Theorem 1 and the
    masked ones leave an adaptation residual (the masked-out part of B^T P e w^T couples through
    M^-1), with an exact non-zero value at a rational point."""
    spec = _full_inertia_spacecraft()
    dyn = dynamics(spec)
    assert any(dyn.M[r, c] != 0 for r in range(3) for c in range(3) if r != c)
    a = agent(dyn, "")
    regs = {k: factorize(k, getattr(dyn, k), spec.parameters) for k in ("M", "C", "G")}
    full = lyapunov.theorem_1(a, regs, "full")
    assert full.decision.holds is True
    assert all(d.holds is True for d in full.parts.values())
    masked = lyapunov.theorem_1(a, regs, "masked")
    assert masked.decision.holds is False
    assert masked.parts["state_dependent_weights"].holds is True
    adaptation = masked.parts["adaptation"]
    assert adaptation.holds is False and adaptation.witness not in (None, 0)
    assert "adaptation" in masked.decision.why
    # the residual is named by the Theta estimates it holds (not K_tau: its law is unmasked)
    named = adaptation.why if adaptation.residual is None else str(adaptation.residual)
    assert "Theta_" in named and "K_tau" not in named


def test_theorems_per_structure_on_the_diagonal_spacecraft(derived) -> None:
    der = derived("spacecraft")
    for s in ("full", "masked"):
        for name in ("theorem_1", "theorem_2"):
            assert der.structures[s][name].holds is True, (s, name)
        for name in ("theorem_1_with_injection", "theorem_2_with_sibling_injection"):
            c = der.structures[s][name]
            assert c.holds is False and c.parts["adaptation"].holds is True, (s, name)
            assert "(proved)" in c.parts["injection"].why


def test_arm_structures(derived) -> None:
    """q-dependent M: Theorem 1 fails for both structures through the weights; the masked
    estimates also leave an adaptation residual (non-diagonal M^-1(q)); with full estimates the
    adaptation part is zero at exact random points (undecided symbolically: M^-1 is sampled)."""
    der = derived("planar_arm2")
    full, masked = (der.structures[s]["theorem_1"] for s in ("full", "masked"))
    for t in (full, masked):
        assert t.holds is False and t.parts["state_dependent_weights"].holds is False
    assert masked.parts["adaptation"].holds is False
    assert masked.parts["adaptation"].witness is not None
    assert full.parts["adaptation"].holds is None


def test_unknown_structure_is_a_typed_error(derived) -> None:
    der = derived("spacecraft")
    regs = {k: der.regressors[k] for k in ("M", "C", "G")}
    with pytest.raises(UnknownStructureError, match="known structures: full, masked"):
        lyapunov.theorem_1(der.own, regs, "diagonal")


def test_theorem_2_needs_a_scalar_lambda_for_non_diagonal_inertia(derived) -> None:
    """spacecraft_full: Theorem 2 fails with the full estimates for Lambda = diag(lambda_k)
    (the weight M_i^-1 Lambda^-1 of K~ is not symmetric when M_i^-1 and Lambda do not commute)
    and holds with Lambda = lambda I; Theorem 1 holds (its weight Lambda^-1 is symmetric). The
    system declares the scalar form, so its derivation proves both theorems for it."""
    der = derived("spacecraft_full")
    assert der.spec.lambda_form == "scalar"
    assert der.checks["theorem_1"].holds is True and der.checks["theorem_2"].holds is True
    assert der.failed() == []
    fregs = der.follower_regressors()
    t2, _ = lyapunov.theorem_2_pair(der.leader, der.follower, fregs, "full", "diagonal")
    assert t2.decision.holds is False and t2.parts["adaptation"].witness not in (None, 0)
    assert t2.parts["state_dependent_weights"].holds is True
    own = {k: der.regressors[k] for k in ("M", "C", "G")}
    assert lyapunov.theorem_1(der.own, own, "full").decision.holds is True  # diagonal Lambda
    # Independently of derive.mechanics.gain_form: the diagonal loop with lambda_2, lambda_3 :=
    # lambda_1.
    loop, _ = lyapunov._follower_loop(der.leader, der.follower, fregs, "full", "diagonal")
    lam = sp.Symbol("lambda_1", positive=True)
    scalar = {sp.Symbol(f"lambda_{k}", positive=True): lam for k in (2, 3)}
    loop.flows = {s: f.xreplace(scalar) for s, f in loop.flows.items()}
    loop.weights = [(X, Y.xreplace(scalar), c, syms) for X, Y, c, syms in loop.weights]
    R, Rq = loop.residual()
    assert loop.decide(R.select(loop.ring.mask(loop.injection), present=False)).holds is True
    assert loop.decide(Rq).holds is True


@pytest.mark.parametrize("name", ["pendulum", "planar_arm2", "spacecraft"])
def test_stand_ins_give_the_same_residual(name: str, derived, monkeypatch) -> None:
    """C, G and phi enter the closed loop as symbols the ring converts to the entries: the
    residual is exactly the one of the closed loop built with the entries themselves."""
    from elsync.derive.exact.algebra import ring_identity

    der = derived(name)
    regs = {k: der.regressors[k] for k in ("M", "C", "G")}
    out = {}
    for flag in (True, False):
        monkeypatch.setattr(lyapunov, "STAND_INS", flag)
        loop, _ = lyapunov._leader_loop(der.own, regs, "full")
        R, Rq = loop.residual()
        out[flag] = (loop.ring.expr(R), loop.ring.expr(Rq))
        if flag:
            assert loop.ring.defined  # the stand-ins were used
    for a, b in zip(out[True], out[False], strict=True):
        assert ring_identity(a - b)
    assert not ring_identity(out[True][0] - out[False][0] + 1)
