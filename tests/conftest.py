"""Shared fixtures: each system is derived once per test session."""

from __future__ import annotations

import functools

import pytest

from derive import systems
from derive.derivation import Derivation, derive


@functools.lru_cache(maxsize=None)
def derivation(name: str) -> Derivation:
    """The (cached) derivation of a system."""
    return derive(systems.load(name))


@pytest.fixture(scope="session")
def derived():
    """Callable name -> Derivation, cached for the session."""
    return derivation
