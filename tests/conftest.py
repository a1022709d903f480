"""Shared fixtures: each system is derived once per test session."""

from __future__ import annotations

import functools

import pytest

from derive import systems
from derive.derivation import Derivation, derive
from derive.lagrange import Dynamics, dynamics

# The check names of the derivation.json contract (issue 2), kept independent of derive/.
CHECK_NAMES = (
    "M_symmetric",
    "M_positive_definite",
    "skew_Mdot_minus_2C",
    "regressor_M",
    "regressor_C",
    "regressor_G",
    "regressor_M2M1",
    "regressor_M2M1C1",
    "regressor_M2M1G1",
    "proposition_1",
    "proposition_2",
    "proposition_2_paper_D2",
    "theorem_1",
    "theorem_1_with_injection",
    "theorem_2",
)


@functools.cache
def derivation(name: str) -> Derivation:
    """The (cached) derivation of a system."""
    return derive(systems.load(name))


@pytest.fixture(scope="session")
def derived():
    """Callable name -> Derivation, cached for the session."""
    return derivation


@functools.cache
def dynamics_of(name: str) -> Dynamics:
    """The (cached) dynamics of a system (no proofs)."""
    return dynamics(systems.load(name))


@pytest.fixture(scope="session")
def dyn_of():
    """Callable name -> Dynamics, cached for the session."""
    return dynamics_of


@pytest.fixture(scope="session")
def mrp_published(tmp_path_factory):
    """``elsync derive spacecraft_mrp --allow-failed-checks`` into a session folder, once (about
    95 s on 2 cores): tests/test_mrp_library.py and the MRP case of tests/test_codegen_b2b.py
    share it. Returns the pipeline's Outcome (``.folder`` is the published tree)."""
    from derive import pipeline

    return pipeline.run("spacecraft_mrp", tmp_path_factory.mktemp("mrp"), allow_failed=True,
                        force=True)
