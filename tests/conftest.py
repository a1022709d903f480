"""Shared fixtures: each system is derived once per test session."""

from __future__ import annotations

import functools

import pytest

from derive import systems
from derive.derivation import Derivation, derive
from derive.lagrange import Dynamics, dynamics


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
