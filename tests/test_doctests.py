"""The examples in the public API and in the modules whose docstrings teach their use run
as doctests (make test)."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = ["elsync", "elsync.derive.checks", "elsync.derive.codegen.reference",
           "elsync.derive.codegen.golden", "elsync.derive.treecheck",
           "elsync.runtime.integrators", "elsync.runtime.api", "elsync.runtime.flight",
           "elsync.runtime.stream", "elsync.derive.precision",
           "elsync.derive.mechanics.regroup", "elsync.derive.codegen.float_bound"]


@pytest.mark.parametrize("name", MODULES)
def test_examples_run(name: str) -> None:
    res = doctest.testmod(importlib.import_module(name), verbose=False)
    assert res.attempted > 0 and res.failed == 0, res
