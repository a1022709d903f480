"""derive.proofs.cross_form: cross-agent regressors formed in the ring when det M_i separates into a
parameter monomial times a state factor. A small non-MRP system (det M = m_1 m_2 (1 + q_2^2))
against the SymPy expansion path and an exact evaluation of M_j M_i^-1 [C_i, G_i] at rational
points (the oracle: SymPy's own inverse there); the proofs refute a corrupted phi; the work
budget gives undecided regressors with the budget named. The MRP spacecraft itself is derived in
tests/test_derivation.py::test_mrp_outcomes (slow) and tests/test_mrp_library.py."""

from __future__ import annotations

import random
from dataclasses import replace

import pytest
import sympy as sp

from elsync.derive import derivation, systems
from elsync.derive.mechanics.agent import agent, cross_terms
from elsync.derive.mechanics.lagrange import dynamics
from elsync.derive.mechanics.model import spec_from_fields
from elsync.derive.proofs import cross_form, cross_proof
from elsync.derive.regressors.regressor import try_factorize

q1, q2, qd1, qd2 = sp.symbols("q_1 q_2 qd_1 qd_2", real=True)
m1, m2 = sp.symbols("m_1 m_2", positive=True)


@pytest.fixture(scope="module")
def pair():
    """A 2-DOF system with q-dependent M whose det = m_1 m_2 (1 + q_2^2) (1 + q_1^2) separates,
    with a gravity-like G so that every cross-agent regressor is non-trivial."""
    L = (m1 * (1 + q2**2) * qd1**2 + m2 * (1 + q1**2) * qd2**2) / 2 - m2 * q2**2 / 2
    spec = spec_from_fields("sep2", DESCRIPTION="t", KIND="lagrangian", q=(q1, q2),
                            qd=(qd1, qd2), parameters=(m1, m2), lagrangian=L,
                            nominal={m1: 1, m2: 2})
    dyn = dynamics(spec)
    return agent(dyn, "i"), agent(dyn, "j")


def _value_at_point(E: sp.MatrixBase, rng: random.Random) -> sp.Matrix:
    syms = sorted(E.free_symbols, key=lambda s: s.name)
    return sp.Matrix(E).xreplace({s: sp.Rational(rng.randint(1, 9), rng.randint(1, 9))
                                  for s in syms})


def test_separation_reads_the_factors() -> None:
    Jx, Jy = sp.symbols("J_x J_y", positive=True)
    s = sp.Symbol("s", real=True)
    sep = cross_form.separation(12 * Jx * Jy**2 * (1 + s**2) ** 3, (Jx, Jy))
    assert sep.number == 12 and sep.monomial == {Jx: 1, Jy: 2}
    assert sep.state == ((1 + s**2, 3),)
    assert cross_form.separation(Jx * Jy, (Jx, Jy)) is None  # constant M: the SymPy path
    assert cross_form.separation((Jx + s**2) * Jy, (Jx, Jy)) is None  # mixed factor
    assert cross_form.separation((Jx + Jy) * (1 + s**2), (Jx, Jy)) is None  # not a monomial


def test_exact_division() -> None:
    from elsync.derive.exact.ring import Ring

    x, y = sp.symbols("x y")
    R = Ring()
    p, f = R.conv((x**2 - y**2) * (x + 3 * y) / 7), R.conv(x - y)
    assert R.expr(cross_form.exquo(p, f)).equals(sp.expand((x + y) * (x + 3 * y) / 7))
    assert cross_form.exquo(R.conv(x**2 + y**2), f) is None
    g = R.conv(y - x)  # monic in the packed order (y is the later generator): integer path
    assert R.expr(cross_form.exquo(p, g)).equals(sp.expand(-(x + y) * (x + 3 * y) / 7))
    assert cross_form.exquo(R.conv(x * y + 1), g) is None


def test_forms_match_the_sympy_path_and_the_exact_values(pair) -> None:
    leader, follower = pair
    out = cross_form.forms(leader, follower)
    assert out is not None
    cross = cross_terms(leader, follower)
    params = leader.parameters + follower.parameters
    rng = random.Random(5)
    for k in cross_form.NAMES:
        reg = out.regressors[k]
        assert reg.exists and reg.decided and reg.phi is not None
        assert not (reg.phi.free_symbols & set(params))  # phi depends on the state only
        old = try_factorize(k, cross[k], params)  # the SymPy expansion path (small system)
        assert set(reg.theta) == set(old.theta) and reg.m == old.m
        diff = sp.Matrix(reg.Theta) * sp.Matrix(reg.phi) - cross[k]
        for _ in range(3):
            assert sp.simplify(_value_at_point(diff, rng)) == sp.zeros(*diff.shape)
    assert {str(t) for t in out.regressors["M2M1"].theta} == {"m_1_j/m_1_i", "m_2_j/m_2_i"}


def test_proofs_hold_and_refute_a_corrupted_phi(pair) -> None:
    leader, follower = pair
    out = cross_form.forms(leader, follower)
    checks = cross_proof.proofs(out, leader, follower)
    for k in cross_form.NAMES:
        assert checks[k]().holds is True, k
    for k in ("M2M1", "M2M1C1"):
        reg = out.regressors[k]
        phi = sp.Matrix(reg.phi)
        phi[0, 0] = 2 * phi[0, 0] + 1
        bad = replace(out, regressors={**out.regressors, k: replace(reg, phi=phi)})
        d = cross_proof.proofs(bad, leader, follower)[k]()
        assert d.holds is False and d.witness is not None and d.witness != 0, k
    # M2M1C1's proof (M_i Z = C_i, Theta* phi = M_j Z) does not lean on M2M1's phi
    reg = out.regressors["M2M1"]
    bad = replace(out, regressors={**out.regressors,
                                   "M2M1": replace(reg, phi=sp.ImmutableMatrix(2 * reg.phi))})
    checks = cross_proof.proofs(bad, leader, follower)
    assert checks["M2M1"]().holds is False and checks["M2M1C1"]().holds is True


def test_work_budget_gives_undecided_regressors(pair) -> None:
    leader, follower = pair
    out = cross_form.forms(leader, follower, max_work=10)
    for k in cross_form.NAMES:
        reg = out.regressors[k]
        assert reg.exists is False and reg.decided is False
        assert "work budget" in reg.reason and "max_work = 10" in reg.reason
        d = cross_proof.proofs(out, leader, follower)[k]()
        assert d.holds is None and "work budget" in d.why


def test_one_dof_with_gravity() -> None:
    """1 x 1 M = m (1 + q^2) (det as SymPy's cancel leaves it, unfactored) with G = k q: the
    forms exist, M2M1G1 = (m_j k_i / m_i) (1 + q_j^2) q_i / (1 + q_i^2), and they are proved."""
    q, qd = sp.symbols("q qd", real=True)
    m, k = sp.symbols("m k", positive=True)
    spec = spec_from_fields("sep1", DESCRIPTION="t", KIND="lagrangian", q=(q,), qd=(qd,),
                            parameters=(m, k), lagrangian=m * (1 + q**2) * qd**2 / 2 - k * q**2 / 2,
                            nominal={m: 1, k: 2})
    dyn = dynamics(spec)
    leader, follower = agent(dyn, "i"), agent(dyn, "j")
    out = cross_form.forms(leader, follower)
    assert out is not None
    g1 = out.regressors["M2M1G1"]
    mi, ki = leader.parameters
    mj, _ = follower.parameters
    qi, qj = leader.q[0], follower.q[0]
    assert g1.theta == (ki * mj / mi,)
    assert sp.simplify(g1.phi[0, 0] - (1 + qj**2) * qi / (1 + qi**2)) == 0
    checks = cross_proof.proofs(out, leader, follower)
    assert all(checks[n]().holds is True for n in cross_form.NAMES)


def test_derivation_uses_the_ring_path_only_when_det_separates_with_state(monkeypatch) -> None:
    """Constant M (the paper's spacecraft): the SymPy path as before; the arm: certificates."""
    calls = []
    real = cross_form.forms

    def spy(leader, follower, *a, **k):
        out = real(leader, follower, *a, **k)
        calls.append(out is not None)
        return out

    monkeypatch.setattr(cross_form, "forms", spy)
    dyn = dynamics(systems.load("spacecraft"))
    regs, checks = derivation._cross_regressors(agent(dyn, "i"), agent(dyn, "j"))
    assert calls == [False] and all(checks[k]().holds for k in cross_form.NAMES)
    assert regs["M2M1"].terms is None


def test_not_formed_within_budget_is_a_typed_refusal(monkeypatch, tmp_path) -> None:
    """Over the work budget the derivation reports the cross-agent checks undecided (not
    failed), the report says so (``decided: false``, read by the runtime) and code generation
    refuses with a typed error naming the regressor, even with the override."""
    from elsync.derive import report
    from elsync.derive.codegen import generate
    from elsync.derive.codegen.errors import CodegenError

    monkeypatch.setattr(cross_form, "MAX_WORK", 10)
    L = (m1 * (1 + q2**2) * qd1**2 + m2 * (1 + q1**2) * qd2**2) / 2 - m2 * q2**2 / 2
    spec = spec_from_fields("sep2", DESCRIPTION="t", KIND="lagrangian", q=(q1, q2),
                            qd=(qd1, qd2), parameters=(m1, m2), lagrangian=L,
                            nominal={m1: 1, m2: 2})
    der = derivation.derive(spec)
    for k in cross_form.NAMES:
        c = der.checks[f"regressor_{k}"]
        assert c.holds is None and "work budget" in c.decision.why, k
    regs = report.to_json(der)["regressors"]
    assert regs["M2M1"]["decided"] is False and regs["M2M1"]["exists"] is False
    with pytest.raises(CodegenError, match="regressor M2M1 unavailable.*work budget"):
        generate(der, tmp_path / "sep2", der.failed())
    assert not list((tmp_path / "sep2").glob("*.c"))


def test_sympy_path_over_its_expansion_budget_is_undecided(monkeypatch) -> None:
    """The SymPy expansion path (det without a state factor) keeps its size budget: over it the
    forms are not expanded and their checks are undecided with the size named."""
    monkeypatch.setattr(derivation, "CROSS_EXPANSION_BUDGET", 0)
    der = derivation.derive(systems.load("spacecraft"))
    for k in cross_form.NAMES:
        assert der.regressors[k].phi is None
        c = der.checks[f"regressor_{k}"]
        assert c.holds is None and "over the budget 0" in c.decision.why, k
