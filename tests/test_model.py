"""System modules: registry, validation errors naming the field, names, labels and units."""

from __future__ import annotations

import types

import pytest
import sympy as sp

from elsync.derive import systems
from elsync.derive.errors import SystemDefinitionError, SystemNameError, UnknownSystemError
from elsync.derive.mechanics.model import REQUIRED_FIELDS, check_name, spec_from_module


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


def test_user_mistakes_name_the_actual_problem(tmp_path) -> None:
    """Issue 23's smaller mistakes: a symbol re-created without its assumptions, a misspelled
    field, a scenario file that does not exist; hints name the command of this installation."""
    v, b = sp.Symbol("v", real=True), sp.Symbol("a")  # 'a' again, without positive=True
    with pytest.raises(SystemDefinitionError, match=r"uses a symbol a that is not the declared "
                       r"a: .*no assumptions instead of positive=True"):
        spec_from_module("fake", _module(lagrangian=b * v**2 / 2))
    with pytest.raises(SystemDefinitionError,
                       match=r"'nominal' is missing \(the module defines 'nominals'"):
        spec_from_module("fake", _module(nominal=None, nominals={}))
    with pytest.raises(SystemDefinitionError, match=r"'nominal' is missing$"):
        spec_from_module("fake", _module(nominal=None, unrelated=1))
    from elsync.runtime.errors import ScenarioFileError
    from elsync.runtime.scenario import resolve_file

    for bad, why in (("nope.toml", "not found"), (str(tmp_path), "is a folder")):
        with pytest.raises(ScenarioFileError, match=why) as err:
            resolve_file(bad)
        assert err.value.item == bad and "paper_mu1" in str(err.value)
    from elsync.derive import resources

    assert resources.derive_hint("x", True) == "`make derive SYSTEM=x ALLOW_FAILED_CHECKS=1`"


def test_labels_and_units_default_and_validate() -> None:
    spec = spec_from_module("fake", _module())
    assert spec.labels == {"q": ("q_1",), "qd": ("qd_1",)}
    assert spec.units == {"q": ("",), "qd": ("",)}
    spec = spec_from_module(
        "fake", _module(LABELS={"q": ["angle"]}, UNITS={"q": ["rad"], "qd": ["rad/s"]})
    )
    assert spec.labels == {"q": ("angle",), "qd": ("qd_1",)}
    assert spec.units == {"q": ("rad",), "qd": ("rad/s",)}
    for bad in ({"q": ["a", "b"]}, {"x": ["a"]}, {"q": [3]}, {"q": ["*/"]}, {"q": [" "]},
                {"q": ["a\nb"]}, ["a"]):
        with pytest.raises(SystemDefinitionError, match="LABELS"):
            spec_from_module("fake", _module(LABELS=bad))


@pytest.mark.parametrize(
    "name",
    ["", "9lives", "my-arm", "my arm", "x;echo", "../x", "_hidden", "_Arm", "a" * 41, "int",
     "while", "bool", "static_assert", "strut", "memo", "isolator", "tolerant", "wcsx", "pair_t",
     "\u00e9t\u00e9", "arm_", "my__arm", "errno", "null", "NULL", "eof", "linux", "fp_arm",
     "Time", "math_x"],
)
def test_bad_system_names_are_refused(name: str) -> None:
    with pytest.raises(SystemNameError) as err:
        check_name(name)
    assert repr(name) in str(err.value)
    with pytest.raises(SystemNameError):
        spec_from_module(name, _module())


@pytest.mark.parametrize("name", ["spacecraft", "arm3", "my_arm_2", "str", "is", "e", "int8",
                                  "Arm", "MyArm3", "ARM", "Int", "timer", "FPGA"])
def test_good_system_names(name: str) -> None:
    assert check_name(name) == name


def test_system_from_keywords_matches_module_contract() -> None:
    from elsync.derive import System

    q, v, a = sp.Symbol("q", real=True), sp.Symbol("v", real=True), sp.Symbol("a", positive=True)
    spec = System("fake", q=[q], qd=[v], parameters=[a], lagrangian=a * v**2 / 2,
                  nominal={a: 1}, labels={"q": ["x"], "qd": ["xdot"]})
    assert spec == spec_from_module("fake", _module(DESCRIPTION="fake", LABELS={
        "q": ["x"], "qd": ["xdot"]}))
    with pytest.raises(SystemDefinitionError, match="'nominal'"):
        System("fake", q=[q], qd=[v], parameters=[a], lagrangian=a * v**2 / 2, nominal={})
    with pytest.raises(SystemNameError):
        System("bad name", q=[q], qd=[v], parameters=[a], lagrangian=a, nominal={a: 1})
