"""Expected outcome of every named check per system (issue 2's table)."""

from __future__ import annotations

import pytest
from conftest import CHECK_NAMES

from derive.derivation import REQUIRED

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


def test_pendulum_outcomes(derived) -> None:
    der = derived("pendulum")
    failing = {n for n, c in der.checks.items() if c.holds is not True}
    assert failing == {
        "proposition_2_paper_D2",
        "theorem_1_with_injection",
        "theorem_2_with_sibling_injection",
    }
    assert der.failed() == []


def test_arm_outcomes(derived) -> None:
    der = derived("planar_arm2")
    assert set(der.failed()) == {
        "regressor_M2M1",
        "regressor_M2M1C1",
        "regressor_M2M1G1",
        "theorem_1",
        "theorem_2",
    }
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
