"""System modules: registry, validation errors naming the field, atomic staging."""

from __future__ import annotations

import types
from pathlib import Path

import pytest
import sympy as sp

from derive import systems
from derive.errors import SystemDefinitionError, UnknownSystemError
from derive.model import REQUIRED_FIELDS, spec_from_module
from derive.staging import staged


def _module(**fields) -> types.ModuleType:
    m = types.ModuleType("fake")
    q, v, a = sp.Symbol("q", real=True), sp.Symbol("v", real=True), sp.Symbol("a", positive=True)
    base = {
        "DESCRIPTION": "fake",
        "q": (q,),
        "qd": (v,),
        "parameters": (a,),
        "lagrangian": a * v**2 / 2,
        "nominal": {a: 1},
    }
    base.update(fields)
    for k, val in base.items():
        if val is not None:
            setattr(m, k, val)
    return m


def test_registry_and_unknown_name() -> None:
    assert {"spacecraft", "spacecraft_mrp", "pendulum", "planar_arm2"} <= set(systems.names())
    assert "_planar_arm" not in systems.names()
    with pytest.raises(UnknownSystemError) as err:
        systems.load("nope")
    assert "pendulum" in str(err.value)


@pytest.mark.parametrize("field", REQUIRED_FIELDS)
def test_missing_field_is_named(field: str) -> None:
    with pytest.raises(SystemDefinitionError) as err:
        spec_from_module("fake", _module(**{field: None}))
    assert err.value.field == field and "missing" in str(err.value)


def test_malformed_fields() -> None:
    x = sp.Symbol("x")
    with pytest.raises(SystemDefinitionError, match="undeclared symbols: x"):
        spec_from_module("fake", _module(lagrangian=x))
    with pytest.raises(SystemDefinitionError, match="nominal"):
        spec_from_module("fake", _module(nominal={}))
    with pytest.raises(SystemDefinitionError, match="not a SymPy Symbol"):
        spec_from_module("fake", _module(q=("q",)))
    with pytest.raises(SystemDefinitionError, match="KIND"):
        spec_from_module("fake", _module(KIND="hamiltonian"))


def test_staging_leaves_nothing_on_failure(tmp_path: Path) -> None:
    target = tmp_path / "sys"
    target.mkdir()
    (target / "keep.txt").write_text("old")
    with pytest.raises(RuntimeError):
        with staged(target) as tmp:
            (tmp / "keep.txt").write_text("new")
            raise RuntimeError("boom")
    assert (target / "keep.txt").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sys"]
    with staged(target) as tmp:
        (tmp / "keep.txt").write_text("new")
    assert (target / "keep.txt").read_text() == "new"
