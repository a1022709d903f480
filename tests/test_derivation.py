"""Expected outcome of every named check per system (issue 2's table)."""

from __future__ import annotations

import pytest
from conftest import CHECK_NAMES

from elsync.derive.derivation import REQUIRED, STRUCTURE_CHECKS
from elsync.derive.regressors.structure import STRUCTURES, UnknownStructureError

NAMES = list(CHECK_NAMES)


@pytest.mark.parametrize("name", ["spacecraft", "pendulum", "planar_arm2"])
def test_every_check_is_present(name: str, derived) -> None:
    checks = list(derived(name).checks)
    assert [c for c in checks if c in NAMES] == NAMES
    assert set(checks) - set(NAMES) == {"theorem_2_with_sibling_injection"}


def test_spacecraft_all_hold_except_injection(derived) -> None:
    der = derived("spacecraft")
    for name, check in der.checks.items():
        injected = name in ("theorem_1_with_injection", "theorem_2_with_sibling_injection")
        assert check.holds is (not injected), name
    assert der.failed() == []
    assert der.failed(structure="full") == [] and der.failed(structure="masked") == []


@pytest.mark.parametrize("name", ["spacecraft", "pendulum", "planar_arm2"])
def test_structure_checks_per_structure(name: str, derived) -> None:
    """Default names hold the default structure's results; every structure has every
    structure-dependent check."""
    der = derived(name)
    assert list(der.structures) == list(STRUCTURES)
    for s in STRUCTURES:
        assert set(der.structures[s]) == set(STRUCTURE_CHECKS)
    for n in STRUCTURE_CHECKS:
        assert der.structures["full"][n] is der.checks[n]
        assert der.check(n, "masked") is der.structures["masked"][n]
    assert der.check("regressor_M", "masked") is der.checks["regressor_M"]
    with pytest.raises(UnknownStructureError):
        der.failed(structure="diagonal")


def test_pendulum_outcomes(derived) -> None:
    der = derived("pendulum")
    failing = {n for n, c in der.checks.items() if c.holds is not True}
    assert failing == {
        "proposition_2_paper_D2",
        "theorem_1_with_injection",
        "theorem_2_with_sibling_injection",
    }
    assert der.failed() == [] and der.failed(structure="masked") == []
    masked = {n for n, c in der.structures["masked"].items() if c.holds is not True}
    assert masked == {"theorem_1_with_injection", "theorem_2_with_sibling_injection"}


def test_arm_outcomes(derived) -> None:
    der = derived("planar_arm2")
    expected = {
        "regressor_M2M1",
        "regressor_M2M1C1",
        "regressor_M2M1G1",
        "theorem_1",
        "theorem_2",
    }
    assert set(der.failed()) == expected
    assert set(der.failed(structure="masked")) == expected
    assert set(der.failed()) <= set(REQUIRED)


@pytest.mark.slow
def test_mrp_outcomes(derived) -> None:
    der = derived("spacecraft_mrp")
    assert der.checks["M_symmetric"].holds is True
    assert der.checks["skew_Mdot_minus_2C"].holds is True
    assert der.checks["proposition_1"].holds is True
    for name in ("theorem_1", "theorem_2"):
        t = der.checks[name]
        assert t.holds is False and t.parts["state_dependent_weights"].holds is False
    for k in ("M", "C"):
        assert der.checks[f"regressor_{k}"].holds is True
    # det M_i = 4096 J_x J_y J_z (1 + s^T s)^6 separates: the cross-agent regressors are formed
    # in the ring (derive.proofs.cross_form) and proved; theta over J_j and the leader's 1/J_i.
    for k in ("M2M1", "M2M1C1", "M2M1G1"):
        assert der.checks[f"regressor_{k}"].holds is True, der.checks[f"regressor_{k}"].decision
    Jx, Jy, Jz = der.leader.parameters
    Jxj, _, _ = der.follower.parameters
    assert Jxj / Jy in der.regressors["M2M1"].theta and der.regressors["M2M1"].m == 27
    assert der.regressors["M2M1C1"].m == 63 and der.regressors["M2M1G1"].m == 0  # G = 0
    assert not (der.regressors["M2M1"].phi.free_symbols
                & set(der.leader.parameters + der.follower.parameters))
    # Theorem 2 fails in its weight part (finding 7); the follower's whole closed loop is over
    # THEOREM_2_PHI_BUDGET, so the sibling variant stays undecided with that reason.
    sib = der.checks["theorem_2_with_sibling_injection"]
    assert sib.holds is None and "THEOREM_2_PHI_BUDGET" in sib.decision.why
