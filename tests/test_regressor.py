"""Linear-in-parameters factorization: exactness, structure, and refusal where no form exists."""

from __future__ import annotations

import pytest
import sympy as sp

from elsync.derive.errors import NoFiniteFactorizationError
from elsync.derive.regressors.regressor import (
    factorize,
    not_separable,
    pole_certificate,
    try_factorize,
)


def _reproduces(reg, E) -> bool:
    return sp.expand(sp.Matrix(reg.Theta) * sp.Matrix(reg.phi) - sp.Matrix(E)) == sp.zeros(*E.shape)


def test_spacecraft_regressors_match_paper(derived) -> None:
    der = derived("spacecraft")
    Jx, Jy, Jz = der.spec.parameters
    M = der.regressors["M"]
    assert M.Theta == sp.diag(Jx, Jy, Jz) and M.phi == sp.eye(3)  # paper eq. (47)
    C = der.regressors["C"]
    assert set(C.theta) == {Jx, Jy, Jz} and C.m == 6  # paper's 9 columns minus 3 zero rows
    assert der.regressors["G"].m == 0
    # Cross-agent terms: the ratios and Gamma products of eq. (48).
    Jxi, Jyi, Jzi = der.leader.parameters
    Jxj, Jyj, Jzj = der.follower.parameters
    assert set(der.regressors["M2M1"].theta) == {Jxj / Jxi, Jyj / Jyi, Jzj / Jzi}
    gammas = {
        Jxj * Jzi / Jxi,
        Jxj * Jyi / Jxi,
        Jyj * Jzi / Jyi,
        Jxi * Jyj / Jyi,
        Jyi * Jzj / Jzi,
        Jxi * Jzj / Jzi,
    }
    assert set(der.regressors["M2M1C1"].theta) == gammas


@pytest.mark.parametrize("name", ["spacecraft", "pendulum", "planar_arm2"])
def test_every_existing_regressor_reproduces_its_matrix(name: str, derived) -> None:
    der = derived(name)
    for k in ("M", "C", "G"):
        reg = der.regressors[k]
        assert reg.exists and _reproduces(reg, getattr(der.dynamics, k))
        # Structure: one non-zero per column of Theta*, exactly on the mask.
        T, mask = sp.Matrix(reg.Theta), sp.Matrix(reg.mask)
        for j in range(reg.m):
            assert [int(T[r, j] != 0) for r in range(T.rows)] == list(mask[:, j])
            assert sum(mask[:, j]) == 1


def test_pendulum_cross_gravity_regressor(derived) -> None:
    der = derived("pendulum")
    t1i, t2i = der.leader.parameters
    t1j, _ = der.follower.parameters
    assert der.regressors["M2M1G1"].theta == (t1j * t2i / t1i,)


def test_arm_cross_regressors_do_not_exist(derived) -> None:
    der = derived("planar_arm2")
    for k in ("M2M1", "M2M1C1", "M2M1G1"):
        reg = der.regressors[k]
        assert not reg.exists and reg.decided
    # M_j M_i^-1: det M_i mixes q and parameters (exact non-separability certificate).
    assert "cos(q_2_i)" in der.regressors["M2M1"].reason
    assert "does not separate" in der.regressors["M2M1"].reason
    for k in ("M2M1C1", "M2M1G1"):
        assert "entry (" in der.regressors[k].reason and "poles" in der.regressors[k].reason


def test_mixed_factor_raises_with_entry() -> None:
    a = sp.Symbol("a", positive=True)
    x = sp.Symbol("x", real=True)
    E = sp.Matrix([[a, 0], [0, sp.sin(a * x)]])
    with pytest.raises(NoFiniteFactorizationError) as err:
        factorize("E", E, (a,))
    assert err.value.entry == (1, 1)
    assert err.value.factor == sp.sin(a * x)
    assert not try_factorize("E", sp.Matrix([[1 / (a + x)]]), (a,)).exists


def test_parameter_free_term_is_refused() -> None:
    a = sp.Symbol("a", positive=True)
    x = sp.Symbol("x", real=True)
    with pytest.raises(NoFiniteFactorizationError):
        factorize("E", sp.Matrix([[a * x + 1]]), (a,))


def test_merging_gives_base_parameters() -> None:
    a, b = sp.symbols("a b", positive=True)
    x = sp.Symbol("x", real=True)
    E = sp.Matrix([[a * x + 2 * b * x, a]])
    reg = factorize("E", E, (a, b))
    # a and b multiply x in entry (0,0); a also stands alone in (0,1): no merge possible there.
    assert _reproduces(reg, E)
    F = sp.Matrix([[a * x + 2 * b * x]])
    merged = factorize("F", F, (a, b))
    assert merged.theta == (a + 2 * b,) and _reproduces(merged, F)


def test_separability_certificates() -> None:
    """Exact certificates: a mixed determinant is refuted, a separable one is not; an entry
    whose mixed pole cancels has no pole certificate, one that keeps it has."""
    a, b = sp.symbols("a b", positive=True)
    x, q = sp.Symbol("x", real=True), sp.Symbol("q", real=True)
    assert not_separable(a * b * (1 + x**2) * sp.cos(q) ** 2, (a, b)) is None
    assert "does not separate" in not_separable(a + b * sp.cos(q) ** 2, (a, b))
    d = a + b * x**2
    assert pole_certificate(sp.Integer(1), d, (a, b)) is not None
    assert pole_certificate(d * x, d, (a, b)) is None


def test_product_pole_certificate_equals_the_expanded_one(derived) -> None:
    """Evaluating M_j adj(M_i) C_i factor by factor gives the certificate of the formed entry."""
    from elsync.derive.regressors.regressor import product_pole_certificate

    der = derived("planar_arm2")
    A, d = der.leader.inverse()
    factors = [sp.Matrix(der.follower.M[0, :]), sp.Matrix(A), sp.Matrix(der.leader.C[:, 0])]
    entry = (factors[0] * factors[1] * factors[2])[0, 0]
    why, seen = product_pole_certificate(factors, d, der.leader.parameters)
    assert seen and why is not None
    assert why == pole_certificate(entry, d, der.leader.parameters)
    zero = [sp.zeros(1, 2), sp.Matrix(A), sp.Matrix(der.leader.C[:, 0])]
    assert product_pole_certificate(zero, d, der.leader.parameters) == (None, False)
