"""Base-parameter regrouping (derive/regressors/base_parameters.py): oracles and bad input."""

from __future__ import annotations

import pytest
import sympy as sp

from elsync.derive.errors import NotLinearInParametersError
from elsync.derive.mechanics.lagrange import dynamics
from elsync.derive.mechanics.model import spec_from_fields
from elsync.derive.regressors.base_parameters import regroup, trig_normal
from elsync.derive.regressors.regressor import factorize
from elsync.derive.systems._planar_arm import planar_arm_physical


@pytest.mark.parametrize("n", [1, 2, 3])
def test_regrouped_lagrangian_equals_physical_and_rank_is_minimal(n: int) -> None:
    f = planar_arm_physical(n)
    bp = regroup("arm", f["lagrangian"], f["physical_parameters"])
    back = bp.lagrangian.xreplace(dict(zip(bp.base, bp.expressions, strict=True)))
    assert trig_normal(back - f["lagrangian"]) == 0  # identical modulo sin^2 + cos^2 = 1
    # Regressor of L in the base parameters: L = sum_k theta_k X_k; its rank is the number
    # of base parameters (the X_k are linearly independent: rank of their coefficient matrix).
    X = [sp.expand(sp.diff(bp.lagrangian, b)) for b in bp.base]
    assert all(not (x.free_symbols & set(bp.base)) for x in X)
    monos = sorted({m for x in X for m in sp.Add.make_args(x)}, key=sp.default_sort_key)
    table = sp.Matrix(
        len(X), len(monos), lambda i, j: sp.Poly(X[i], *[]).as_expr().coeff(monos[j])
    )
    assert table.rank() == len(bp.base)
    # Fewer combinations cannot reproduce L: the M, C, G regressors of the system have that rank.
    spec = spec_from_fields(
        "arm", DESCRIPTION="t", KIND="lagrangian", q=f["q"], qd=f["qd"],
        physical_parameters=f["physical_parameters"], lagrangian=f["lagrangian"],
        physical_nominal=f["physical_nominal"],
    )
    dyn = dynamics(spec)
    used = set()
    for name in ("M", "G"):
        used |= set(factorize(name, getattr(dyn, name), spec.parameters).theta)
    assert {s for t in used for s in t.free_symbols} == set(spec.parameters)


def test_known_two_link_regrouping() -> None:
    """The textbook 2R arm: 4 base parameters, with the classical expressions."""
    f = planar_arm_physical(2)
    bp = regroup("arm", f["lagrangian"], f["physical_parameters"])
    m1, m2 = sp.symbols("m_1 m_2", positive=True)
    c1, c2 = sp.symbols("c_1 c_2", positive=True)
    I1, I2 = sp.symbols("Ic_1 Ic_2", positive=True)
    expected = {
        I1 + I2 + m1 * c1**2 + m2 * c2**2 + m2 / 4,  # l_1 = 1/2
        I2 + m2 * c2**2,
        m2 * c2,
        2 * m1 * c1 + m2,
    }
    assert {sp.expand(e) for e in bp.expressions} == {sp.expand(e) for e in expected}


def test_nominal_maps_physically() -> None:
    f = planar_arm_physical(2)
    bp = regroup("arm", f["lagrangian"], f["physical_parameters"])
    values = bp.to_base(f["physical_nominal"])
    for b, e in zip(bp.base, bp.expressions, strict=True):
        assert values[b] == e.xreplace(f["physical_nominal"])
    with pytest.raises(KeyError, match="m_1"):
        bp.to_base({})


def test_no_finite_regrouping_names_the_term() -> None:
    m, k = sp.symbols("m k", positive=True)
    q, v = sp.Symbol("q", real=True), sp.Symbol("v", real=True)
    with pytest.raises(NotLinearInParametersError, match=r"cos\(k\*q\)"):
        regroup("bad", m * v**2 / 2 + sp.cos(k * q), (m, k))
    with pytest.raises(NotLinearInParametersError, match="no parameter"):
        regroup("bad", m * v**2 / 2 + q**2, (m,))


def test_three_link_arm_has_six_base_parameters_in_either_form() -> None:
    """The issue's 8 inertial parameters (m_2, m_3, h_k, I_k; m_1 never enters) and the 9
    physical ones of planar_arm3 (m_k, c_k, Ic_k) both regroup into 2 n = 6 base parameters: per
    link one inertia and one first-moment combination; the masses enter only lumped into the
    previous links' (l m, l^2 m). The two sets agree up to scale under h = m c, I = Ic + m c^2."""
    from elsync.derive.systems._planar_arm import planar_arm

    lin, phys = planar_arm(3), planar_arm_physical(3)
    assert len(lin["parameters"]) == 8 and len(phys["physical_parameters"]) == 9
    a = regroup("arm", lin["lagrangian"], lin["parameters"])
    b = regroup("arm", phys["lagrangian"], phys["physical_parameters"])
    assert len(a.base) == len(b.base) == 6
    m = sp.symbols("m_1:4", positive=True)
    c = sp.symbols("c_1:4", positive=True)
    ic = sp.symbols("Ic_1:4", positive=True)
    sub = {}
    for p in lin["parameters"]:
        kind, k = str(p).split("_")
        k = int(k) - 1
        sub[p] = {"m": m[k], "h": m[k] * c[k], "I": ic[k] + m[k] * c[k] ** 2}[kind]
    for ea in a.expressions:
        ratios = [sp.simplify(eb / ea.xreplace(sub)) for eb in b.expressions]
        assert any(r.is_number and r != 0 for r in ratios), ea


def test_document_terms_reproduce_the_expressions() -> None:
    f = planar_arm_physical(3)
    bp = regroup("arm", f["lagrangian"], f["physical_parameters"])
    doc = bp.document()
    names = {str(p): p for p in bp.physical}
    for b, e in zip(bp.base, bp.expressions, strict=True):
        poly = sum(sp.Rational(t["coeff"]) * sp.Mul(*[names[k] ** v for k, v in
                                                      t["powers"].items()])
                   for t in doc["terms"][str(b)])
        assert sp.expand(poly - e) == 0
        assert doc["expressions"][str(b)] == sp.sstr(e) and doc["latex"][str(b)] == sp.latex(e)
    assert doc["base_nominal"] == {} and doc["physical_nominal"] == {}  # no nominal given


def test_physical_module_fields_are_validated() -> None:
    from types import SimpleNamespace

    from elsync.derive.errors import SystemDefinitionError
    from elsync.derive.regressors.base_parameters import from_module

    f = planar_arm_physical(1)
    good = dict(physical_parameters=f["physical_parameters"], lagrangian=f["lagrangian"],
                physical_nominal=f["physical_nominal"])
    m1 = f["physical_parameters"][0]
    theta = sp.Symbol("theta_1", positive=True)
    for bad, field in (
        ({"physical_nominal": {**f["physical_nominal"], m1: "abc"}}, "physical_nominal"),
        ({"physical_nominal": {**f["physical_nominal"], m1: float("nan")}}, "physical_nominal"),
        ({"physical_parameters": (*f["physical_parameters"], m1)}, "physical_parameters"),
        ({"parameters": (m1,)}, "physical_parameters"),
        ({"physical_parameters": (theta,), "lagrangian": theta * sp.Symbol("v") ** 2,
          "physical_nominal": {theta: 1}}, "physical_parameters"),
    ):
        with pytest.raises(SystemDefinitionError, match=field):
            from_module("arm", SimpleNamespace(**{**good, **bad}))
    namespace, bp = from_module("arm", SimpleNamespace(**good))
    assert bp.nominal == {p: sp.nsimplify(v, rational=True)
                          for p, v in f["physical_nominal"].items()}
    assert namespace.nominal == bp.to_base(bp.nominal)


def _numeric_rank(lagrangian: sp.Expr, params, states, points: int = 60) -> int:
    """Rank of [dL/dtheta_k at random states] (an independent oracle of identifiability: it
    knows nothing of the regrouping's algebra)."""
    import random

    import numpy as np

    rng = random.Random(4)
    cols = [sp.lambdify(states, sp.diff(lagrangian, p), "math") for p in params]
    rows = []
    for _ in range(points):
        x = [rng.uniform(-3, 3) for _ in states]
        rows.append([float(c(*x)) for c in cols])
    return int(np.linalg.matrix_rank(np.array(rows), tol=1e-9))


@pytest.mark.parametrize(("joints", "absolute"), [("RRR", True), ("RRR", False),
                                                  ("PR", False), ("RR", True)])
def test_base_parameters_are_as_many_as_the_numerical_rank(joints: str, absolute: bool) -> None:
    """Arms written the usual way (point masses, v^2 with sin^2 + cos^2 unexpanded): the
    regrouping's count equals the numerical rank of L's regressor at random states (before
    issue 23 sin^2 and cos^2 counted as independent: a 3-link arm got more base parameters
    than its rank)."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from test_chains import chain

    f = chain(list(joints), absolute, [sp.Rational(1, 2), sp.Rational(3, 4), 1, 1], "raw")
    physical = tuple(f["parameters"])
    bp = regroup("arm", f["lagrangian"], physical)
    states = [*f["q"], *f["qd"]]
    rank = _numeric_rank(f["lagrangian"], physical, states)
    assert len(bp.base) == rank == _numeric_rank(bp.lagrangian, bp.base, states)
    back = bp.lagrangian.xreplace(dict(zip(bp.base, bp.expressions, strict=True)))
    assert sp.simplify(back - f["lagrangian"]) == 0  # the same L, with the identity used


def test_parameters_given_directly_are_checked_for_identifiability() -> None:
    """planar_arm2's five parameters have rank 4: I_1 and m_2 both weigh qd1^2, h_1 and m_2
    both weigh g sin(q1), so (dI_1, dh_1, dm_2) = (1, 2, -4) leaves L unchanged; the report
    and the command line say so."""
    from elsync.derive import systems
    from elsync.derive.regressors.base_parameters import identifiability

    spec = systems.load("planar_arm2")
    idf = identifiability(spec.lagrangian, tuple(spec.parameters))
    assert idf.rank == 4 and idf.hidden == ({"I_1": "1", "h_1": "2", "m_2": "-4"},)
    states = [*spec.q, *spec.qd]
    assert _numeric_rank(spec.lagrangian, spec.parameters, states) == 4
    for name in ("spacecraft", "pendulum", "double_pendulum", "planar_arm3"):
        s = systems.load(name)
        assert identifiability(s.lagrangian, tuple(s.parameters)).hidden == (), name
