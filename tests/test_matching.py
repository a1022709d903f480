"""Propositions 1 and 2 (corrected) and the paper's D_2* = G_2."""

from __future__ import annotations

import pytest
import sympy as sp

from elsync.derive.mechanics.agent import Agent
from elsync.derive.proofs import matching


@pytest.mark.parametrize("name", ["spacecraft", "pendulum", "planar_arm2"])
def test_propositions_hold(name: str, derived) -> None:
    der = derived(name)
    assert der.checks["proposition_1"].holds is True
    assert der.checks["proposition_2"].holds is True


def test_paper_D2_holds_only_without_gravity(derived) -> None:
    assert derived("spacecraft").checks["proposition_2_paper_D2"].holds is True
    pend = derived("pendulum").checks["proposition_2_paper_D2"]
    assert pend.holds is False
    # The residual is exactly M_j M_i^-1 G_i: the term the corrected D_j* subtracts.
    der = derived("pendulum")
    t1i, t2i = der.leader.parameters
    t1j, _ = der.follower.parameters
    (qi,) = der.leader.q
    expected = t1j / t1i * sp.Rational(981, 100) * t2i * sp.sin(qi)
    assert sp.simplify(pend.decision.residual[0] - expected) == 0
    assert derived("planar_arm2").checks["proposition_2_paper_D2"].holds is False


def test_wrong_leader_model_is_detected(derived) -> None:
    der = derived("pendulum")
    i = der.leader
    # A follower law built for twice the leader's true inertia no longer matches the leader.
    wrong = Agent(i.tag, i.q, i.qd, i.parameters, sp.ImmutableMatrix(2 * i.M), i.C, i.G, i.renaming)
    residual = matching._follower_residual(wrong, der.follower, der.follower.G)
    assert sp.simplify(residual) != sp.zeros(*residual.shape)
