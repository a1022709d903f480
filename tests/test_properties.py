"""Symmetry, positive definiteness and skew-symmetry, with the bad-input errors."""

from __future__ import annotations

import pytest
import sympy as sp

from elsync.derive.errors import NotPositiveDefiniteError
from elsync.derive.mechanics import properties
from elsync.derive.mechanics.lagrange import Dynamics
from elsync.derive.mechanics.model import SystemSpec


@pytest.mark.parametrize("name", ["spacecraft", "pendulum", "planar_arm2"])
def test_structure_holds(name: str, derived) -> None:
    der = derived(name)
    assert der.checks["M_symmetric"].holds is True
    assert der.checks["skew_Mdot_minus_2C"].holds is True


def test_positive_definiteness_verdicts(derived) -> None:
    assert derived("spacecraft").checks["M_positive_definite"].holds is True
    assert derived("pendulum").checks["M_positive_definite"].holds is True
    arm = derived("planar_arm2").checks["M_positive_definite"]
    assert arm.holds is None and "not sign-definite" in arm.decision.why


def _diag_spec(nominal: dict) -> Dynamics:
    a, b = sp.symbols("a b", real=True)
    q = sp.symbols("q1 q2", real=True)
    v = sp.symbols("v1 v2", real=True)
    spec = SystemSpec(
        "massy", "test", "lagrangian", q, v, (a, b), (a * v[0] ** 2 + b * v[1] ** 2) / 2, nominal
    )
    return Dynamics(
        spec,
        sp.ImmutableMatrix(sp.diag(a, b)),
        sp.ImmutableMatrix(sp.zeros(2, 2)),
        sp.ImmutableMatrix(sp.zeros(2, 1)),
    )


def test_negative_mass_raises() -> None:
    a, b = sp.symbols("a b", real=True)
    dyn = _diag_spec({a: sp.Integer(1), b: sp.Integer(-2)})
    with pytest.raises(NotPositiveDefiniteError, match="leading minor 2"):
        properties.M_positive_definite(dyn)


def test_negative_parameter_symbol_raises() -> None:
    m = sp.Symbol("m", negative=True)
    q, v = sp.Symbol("q", real=True), sp.Symbol("v", real=True)
    spec = SystemSpec(
        "neg", "test", "lagrangian", (q,), (v,), (m,), m * v**2 / 2, {m: sp.Integer(-1)}
    )
    dyn = Dynamics(
        spec, sp.ImmutableMatrix([[m]]), sp.ImmutableMatrix([[0]]), sp.ImmutableMatrix([[0]])
    )
    with pytest.raises(NotPositiveDefiniteError):
        properties.M_positive_definite(dyn)


def test_skew_check_can_fail() -> None:
    a = sp.Symbol("a", positive=True)
    q, v = sp.Symbol("q", real=True), sp.Symbol("v", real=True)
    spec = SystemSpec("x", "test", "lagrangian", (q,), (v,), (a,), a * q**2 * v**2 / 2, {a: 1})
    # A wrong C (zero) for M = a q^2: Mdot - 2C = 2 a q v is not skew.
    dyn = Dynamics(
        spec, sp.ImmutableMatrix([[a * q**2]]), sp.ImmutableMatrix([[0]]), sp.ImmutableMatrix([[0]])
    )
    d = properties.skew_Mdot_minus_2C(dyn)
    assert d.holds is False and d.witness is not None
