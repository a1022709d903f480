"""M, C, G against independent references: sympy.physics.mechanics and Euler's equations."""

from __future__ import annotations

import random

import pytest
import sympy as sp
from sympy.physics.mechanics import LagrangesMethod, dynamicsymbols

from elsync.derive import systems
from elsync.derive.errors import NotLinearInParametersError, SystemDefinitionError
from elsync.derive.mechanics import lagrange
from elsync.derive.mechanics.model import SystemSpec

HOLONOMIC = ["pendulum", "planar_arm2", "planar_arm3", "spacecraft_mrp"]


def _lagranges_method(spec: SystemSpec) -> tuple[sp.Matrix, sp.Matrix, dict]:
    """Mass matrix and forcing of sympy's LagrangesMethod, back in the spec's plain symbols."""
    qf = dynamicsymbols(" ".join(f"x{k}" for k in range(spec.n)))
    qf = list(qf) if isinstance(qf, (list, tuple)) else [qf]
    t = dynamicsymbols._t
    to_f = {
        **{q: f for q, f in zip(spec.q, qf, strict=True)},
        **{v: f.diff(t) for v, f in zip(spec.qd, qf, strict=True)},
    }
    lm = LagrangesMethod(spec.lagrangian.xreplace(to_f), qf)
    lm.form_lagranges_equations()
    back = {}
    for q, v, f in zip(spec.q, spec.qd, qf, strict=True):
        back[f.diff(t)] = v
        back[f] = q
    # Replace derivatives before the functions themselves.
    M = lm.mass_matrix.subs({f.diff(t): v for f, v in zip(qf, spec.qd, strict=True)}).subs(back)
    F = lm.forcing.subs({f.diff(t): v for f, v in zip(qf, spec.qd, strict=True)}).subs(back)
    return sp.Matrix(M), sp.Matrix(F), back


def _numeric_equal(a: sp.Matrix, b: sp.Matrix, symbols: set, trials: int = 5) -> None:
    rng = random.Random(3)
    for _ in range(trials):
        point = {s: sp.Float(rng.uniform(0.2, 1.5), 30) for s in symbols}
        diff = (a - b).xreplace(point).evalf(30)
        scale = max(1.0, float(max(abs(v) for v in a.xreplace(point).evalf(30))))
        assert max(abs(float(v)) for v in diff) < 1e-20 * scale


@pytest.mark.parametrize("name", HOLONOMIC)
def test_matches_sympy_lagranges_method(name: str, dyn_of) -> None:
    dyn = dyn_of(name)
    spec = dyn.spec
    M_ref, forcing, _ = _lagranges_method(spec)
    qd = sp.Matrix(spec.qd)
    syms = set(spec.q) | set(spec.qd) | set(spec.parameters)
    _numeric_equal(dyn.M, M_ref, syms)
    # LagrangesMethod's forcing is -(C qd + G) for a Lagrangian without generalized forces.
    _numeric_equal(-(dyn.C * qd + dyn.G), forcing, syms)


def test_spacecraft_matches_euler_equations(derived) -> None:
    dyn = derived("spacecraft").dynamics
    spec = dyn.spec
    w = sp.Matrix(spec.qd)
    J = sp.diag(*spec.parameters)
    assert dyn.M == J
    assert dyn.G == sp.zeros(3, 1)
    assert sp.expand(dyn.C * w - w.cross(J * w)) == sp.zeros(3, 1)
    # The paper's eq. (46) C matrix, entry by entry.
    Jx, Jy, Jz = spec.parameters
    wx, wy, wz = spec.qd
    paper = sp.Matrix([[0, Jz * wz, -Jy * wy], [-Jz * wz, 0, Jx * wx], [Jy * wy, -Jx * wx, 0]])
    assert dyn.C == paper


def test_planar_arm_known_closed_form(derived) -> None:
    dyn = derived("planar_arm2").dynamics
    q1, q2 = dyn.spec.q
    I1, h1, m2, h2, I2 = dyn.spec.parameters
    l = sp.Rational(1, 2)
    expected = sp.Matrix(
        [
            [I1 + I2 + m2 * l**2 + 2 * h2 * l * sp.cos(q2), I2 + h2 * l * sp.cos(q2)],
            [I2 + h2 * l * sp.cos(q2), I2],
        ]
    )
    assert sp.expand(dyn.M - expected) == sp.zeros(2, 2)


def _spec(lag: sp.Expr, params: tuple, name: str = "bad") -> SystemSpec:
    q, v = sp.symbols("q v", real=True)
    lag = lag.subs({sp.Symbol("Q"): q, sp.Symbol("V"): v})
    return SystemSpec(name, "test", "lagrangian", (q,), (v,), params, lag, {p: 1 for p in params})


@pytest.mark.parametrize(
    "make",
    [
        lambda a, b, q, v: a**2 * v**2 / 2,  # theta^2
        lambda a, b, q, v: v**2 / (2 * a),  # 1/m
        lambda a, b, q, v: a * v**2 / 2 + sp.cos(a * q),  # sin/cos(theta q)
        lambda a, b, q, v: a * b * v**2 / 2,  # theta_1 theta_2
    ],
    ids=["square", "inverse", "inside_cos", "product"],
)
def test_not_linear_in_parameters_names_the_term(make) -> None:
    a, b = sp.symbols("a b", positive=True)
    q, v = sp.symbols("q v", real=True)
    spec = SystemSpec(
        "bad", "test", "lagrangian", (q,), (v,), (a, b), make(a, b, q, v), {a: 1, b: 1}
    )
    with pytest.raises(NotLinearInParametersError) as err:
        lagrange.dynamics(spec)
    assert "term" in str(err.value) and err.value.term is not None
    assert err.value.term.free_symbols & {a, b}


def test_gyroscopic_term_rejected() -> None:
    a = sp.Symbol("a", positive=True)
    q, v = sp.symbols("q v", real=True)
    spec = SystemSpec(
        "gyro", "test", "lagrangian", (q,), (v,), (a,), a * v**2 / 2 + a * q * v, {a: 1}
    )
    with pytest.raises(SystemDefinitionError, match="linear in qd"):
        lagrange.dynamics(spec)


def test_all_registered_systems_derive_dynamics() -> None:
    for name in systems.names():
        if name == "spacecraft_mrp":
            continue  # covered (slowly) through the shared fixture
        dyn = lagrange.dynamics(systems.load(name))
        assert dyn.M.shape == (dyn.n, dyn.n) and dyn.G.shape == (dyn.n, 1)


def test_physical_parameters_match_lagranges_method_on_the_physical_lagrangian(dyn_of) -> None:
    """planar_arm3 is written in physical parameters: M and the forcing derived in the base
    parameters, with theta = theta(phi), equal LagrangesMethod applied to the physical L."""
    from elsync.derive.systems._planar_arm import planar_arm_physical

    dyn = dyn_of("planar_arm3")
    spec = dyn.spec
    f = planar_arm_physical(3)
    physical = SystemSpec(
        "phys", "oracle", "lagrangian", spec.q, spec.qd, f["physical_parameters"],
        f["lagrangian"], f["physical_nominal"],
    )
    M_ref, forcing, _ = _lagranges_method(physical)
    to_phys = dict(zip(spec.physical.base, spec.physical.expressions, strict=True))
    qd = sp.Matrix(spec.qd)
    syms = set(spec.q) | set(spec.qd) | set(f["physical_parameters"])
    _numeric_equal(dyn.M.xreplace(to_phys), M_ref, syms)
    _numeric_equal(-(dyn.C * qd + dyn.G).xreplace(to_phys), forcing, syms)
