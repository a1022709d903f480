"""The ring split of E = sum_k theta_k E_k (derive/exact/linear_form.py): the same regressors as the
SymPy path on polynomial systems, exact on rational ones, and SymPy's refusals kept."""

from __future__ import annotations

import pytest
import sympy as sp

from elsync.derive import systems
from elsync.derive.errors import NoFiniteFactorizationError
from elsync.derive.exact import linear_form
from elsync.derive.exact.algebra import ring_identity
from elsync.derive.mechanics.lagrange import dynamics
from elsync.derive.regressors.regressor import _factorize_sympy, factorize

x, y = sp.symbols("x y", real=True)
a, b = sp.symbols("a b", positive=True)


@pytest.mark.parametrize(
    "name", ["spacecraft", "pendulum", "spacecraft_full", "planar_arm2", "planar_arm3"]
)
def test_same_regressors_as_sympy(name: str) -> None:
    spec = systems.load(name)
    dyn = dynamics(spec)
    for key in ("M", "C", "G"):
        E = getattr(dyn, key)
        fast, slow = factorize(key, E, spec.parameters), _factorize_sympy(key, E, spec.parameters)
        for f in ("theta", "Theta", "phi", "mask"):
            assert sp.srepr(getattr(fast, f)) == sp.srepr(getattr(slow, f)), (key, f)


def test_rational_entries_are_exact_and_compact() -> None:
    """MRP: Theta* phi = E exactly, phi entries are a numerator over (1 + sigma^T sigma)^k."""
    spec = systems.load("spacecraft_mrp")
    dyn = dynamics(spec)
    s2 = sum(q**2 for q in spec.q) + 1
    for key in ("M", "C"):
        E = getattr(dyn, key)
        reg = factorize(key, E, spec.parameters)
        assert set(reg.theta) == set(spec.parameters)
        D = sp.Matrix(reg.Theta) * sp.Matrix(reg.phi) - E
        assert all(ring_identity(e) for e in D)
        assert not ring_identity(D[0, 0] + reg.phi[0, 0])
        assert all(e == 0 or any(p.base == s2 and p.exp < 0 for p in e.atoms(sp.Pow))
                   for e in reg.phi)


def test_merging_and_numbers() -> None:
    """Proportional coefficient matrices merge (2a + 3b), numbers go into phi."""
    c = sp.Symbol("c", positive=True)
    E = sp.Matrix([[2 * a * x + 3 * b * x, 4 * a * y + 6 * b * y], [c * y**2 / 2, 0]])
    reg = factorize("E", E, (a, b, c))
    assert sp.expand(sp.Matrix(reg.Theta) * sp.Matrix(reg.phi) - E) == sp.zeros(2, 2)
    assert set(reg.theta) == {2 * a + 3 * b, c}
    slow = _factorize_sympy("E", E, (a, b, c))
    assert sp.srepr(reg.phi) == sp.srepr(slow.phi) and reg.theta == slow.theta


@pytest.mark.parametrize(
    "entry",
    [x / (a + 1), a * sp.sin(a * x), x + a * y],  # parameter denominator, mixed, parameter-free
)
def test_outside_the_ring_case_sympy_decides(entry: sp.Expr) -> None:
    E = sp.Matrix([[entry]])
    assert linear_form.groups(E, (a, b)) is None
    if entry == x / (a + 1):
        assert factorize("E", E, (a, b)).theta == (1 / (a + 1),)
    else:
        with pytest.raises(NoFiniteFactorizationError):
            factorize("E", E, (a, b))
