"""A system written in physical parameters, end to end (issue 10 items 2 and 4), and system names
with upper-case letters (the C prefix ``<name>_``, macros ``<NAME>_``).

One module-scoped derivation through the command line (a 1-link arm with gravity in m, c, Ic
named ``PhysArm``: about 10 s of CPU) serves every test: the base-parameter map is rendered in
derivation.md / derivation.json and copied into layout.json, agents may give physical values
(mapped exactly, the same simulation bit for bit as the equivalent base values), bad tables are
typed errors naming the key, and a second system differing only by case is refused.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from elsync.runtime import errors as E
from elsync.runtime import simulate
from elsync.runtime.scenario import from_dict

ROOT = Path(__file__).resolve().parents[1]
ARM = '''"""One-link arm with gravity in physical parameters."""
import sympy as sp

DESCRIPTION = "one-link arm, physical parameters"
KIND = "lagrangian"
th = sp.Symbol("th", real=True)
w = sp.Symbol("w", real=True)
m, c, Ic = sp.symbols("m c Ic", positive=True)
q = (th,)
qd = (w,)
physical_parameters = (m, c, Ic)
lagrangian = (Ic + m * c**2) * w**2 / 2 - sp.Rational(981, 100) * m * c * sp.sin(th)
physical_nominal = {m: 1.0, c: 0.25, Ic: 0.02}
LABELS = {"q": ["joint"], "qd": ["joint rate"]}
UNITS = {"q": ["rad"], "qd": ["rad/s"]}
'''
PHYS = {1: {"m": 1.0, "c": 0.25, "Ic": 0.02}, 2: {"m": 0.7, "c": 0.3, "Ic": 0.011},
        3: {"m": 1.3, "c": 0.1, "Ic": 0.037}}


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "elsync", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=900)


@pytest.fixture(scope="module")
def arm(tmp_path_factory) -> Path:
    work = tmp_path_factory.mktemp("phys")
    (work / "PhysArm.py").write_text(ARM)
    res = _cli("derive", "./PhysArm.py", "--out", "gen", "-q", cwd=work)
    assert res.returncode == 0, res.stderr
    return work / "gen" / "PhysArm"


def _scenario(params: dict[int, dict]) -> dict:
    return {"name": "phys", "edges": [[0, 1], [1, 2], [0, 3]],
            "gains": {"k_p": 50.0, "k_v": 10.0, "Q": 10.0, "S": 10.0},
            "limits": {"tau_max": 5.0, "delta": 0.5, "mu": 1.0},
            "reference": {"amplitude": 0.5, "omega": 0.5},
            "output": {"t_final": 3.0, "dt": 0.01},
            "agents": [{"id": k, "params": p, "q0": 0.1 * k} for k, p in params.items()]}


def _exact_base(p: dict) -> list[float]:
    """Oracle: theta_1 = Ic + c^2 m, theta_2 = c m in exact rationals at the binary floats."""
    m, c, ic = (sp.Rational(p[k]) for k in ("m", "c", "Ic"))
    return [float(ic + c**2 * m), float(c * m)]


def test_mapping_in_reports_and_layout(arm: Path) -> None:
    der = json.loads((arm / "derivation.json").read_text())
    lay = json.loads((arm / "layout.json").read_text())
    bp = der["base_parameters"]
    assert lay["physical_parameters"] == bp  # copied, not recomputed
    assert bp["physical"] == ["m", "c", "Ic"] and bp["base"] == ["theta_1", "theta_2"]
    assert bp["expressions"] == {"theta_1": "Ic + c**2*m", "theta_2": "c*m"}
    assert bp["physical_nominal"] == {"m": "1", "c": "1/4", "Ic": "1/50"}
    assert bp["base_nominal"] == {"theta_1": "33/400", "theta_2": "1/4"}
    assert lay["parameters"] == bp["base"]
    md = (arm / "derivation.md").read_text()
    assert "## Base parameters" in md and "$Ic + c^{2} m$" in md and "`c*m`" in md


def test_physical_values_give_the_same_simulation_bit_for_bit(arm: Path) -> None:
    phys = from_dict(_scenario(PHYS), "phys", generated=arm)
    base = {k: dict(zip(("theta_1", "theta_2"), _exact_base(p), strict=True))
            for k, p in PHYS.items()}
    ref = from_dict(_scenario(base), "phys", generated=arm)
    for k, p in PHYS.items():
        assert phys.agent(k).params.tolist() == _exact_base(p)  # correctly rounded, exact
    a, b = simulate(phys), simulate(ref)
    for var in ("q", "qd", "tau_c", "tau", "error_sync"):
        assert np.array_equal(a[var].values, b[var].values), var
    assert a.axis.values.tolist() == ["th"] and a.attrs["q_labels"] == ["joint"]
    assert a.q.attrs["units"] == ["rad"] and a.qd.attrs["units"] == ["rad/s"]
    from elsync.runtime import plots
    from elsync.runtime.simulate import simulate as run

    res = run(from_dict({**_scenario(PHYS), "output": {"t_final": 0.1}}, "phys", generated=arm))
    assert plots.label(res, False, 0) == "joint (rad)"
    assert plots.label(res, True, 0) == "joint rate (rad/s)"


@pytest.mark.parametrize(("params", "cls", "item"), [
    ({"m": 1.0, "c": 0.25, "theta_1": 0.1}, E.ParameterError, "agent 1.params.theta_1"),
    ({"m": 1.0, "c": 0.25}, E.ParameterError, "agent 1.params.Ic"),
    ({"theta_1": 0.1}, E.ParameterError, "agent 1.params.theta_2"),
    ({"m": 1.0, "c": 0.25, "Ic": 0.02, "l": 1.0}, E.ScenarioError, "agent 1.params.l"),
    ({"m": 1.0, "c": 0.25, "Ic": "x"}, E.ParameterError, "agent 1.params.Ic"),
    ({"m": -1.0, "c": 0.25, "Ic": 0.0}, E.InertiaError, "agent 1"),
])
def test_bad_parameter_tables_name_the_key(arm: Path, params: dict, cls: type,
                                           item: str) -> None:
    with pytest.raises(cls) as err:
        from_dict(_scenario({**PHYS, 1: params}), "phys", generated=arm)
    assert err.value.item == item, str(err.value)


def test_upper_case_name_prefixes_symbols_and_macros(arm: Path) -> None:
    """The library compiled and self-tested (the fixture); every macro is PHYSARM_..., every
    function PhysArm_..."""
    import re

    header = (arm / "PhysArm.h").read_text()
    macros = re.findall(r"^#\s*define\s+(\w+)", header, flags=re.M)
    assert macros and all(m.startswith("PHYSARM_") for m in macros), macros
    funcs = re.findall(r"^[\w ]*?\b(\w+)\s*\(", header, flags=re.M)
    funcs = [f for f in funcs if not f.isupper() and f not in ("defined",)]
    assert funcs and all(f.startswith("PhysArm_") for f in funcs), funcs


def test_names_differing_only_by_case_are_refused(arm: Path) -> None:
    work = arm.parent.parent
    (work / "physarm.py").write_text(ARM)
    before = sorted(p.name for p in arm.parent.iterdir())
    res = _cli("derive", "./physarm.py", "--out", "gen", cwd=work)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "differs only by case" in res.stderr and "PhysArm" in res.stderr
    assert sorted(p.name for p in arm.parent.iterdir()) == before  # nothing written


@pytest.mark.parametrize(("name", "why"), [
    ("eof", "C macro EOF"), ("Arm_", "double underscore"), ("my__arm", "double underscore"),
    ("while", "C keyword"), ("Time", "TIME_"), ("strarm", "reserved"),
])
def test_bad_names_through_the_cli(tmp_path: Path, name: str, why: str) -> None:
    (tmp_path / f"{name}.py").write_text(ARM)
    res = _cli("derive", f"./{name}.py", "--out", "gen", cwd=tmp_path)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert why in res.stderr and repr(name) in res.stderr
    assert not (tmp_path / "gen").exists()  # nothing written


def test_bad_names_through_the_python_api() -> None:
    from elsync.derive import System
    from elsync.derive.errors import SystemNameError

    th, w, a = sp.Symbol("th", real=True), sp.Symbol("w", real=True), sp.Symbol("a",
                                                                                positive=True)
    ok = System("MyPendulum", q=[th], qd=[w], parameters=[a], lagrangian=a * w**2 / 2,
                nominal={a: 1})
    assert ok.name == "MyPendulum"
    for bad in ("NULL", "_Arm", "arm__1", "errno", "int", "9arm", "my-arm"):
        with pytest.raises(SystemNameError, match=repr(bad)):
            System(bad, q=[th], qd=[w], parameters=[a], lagrangian=a * w**2 / 2,
                   nominal={a: 1})
    phys = System("PhysArm", q=[th], qd=[w], lagrangian=a * sp.Symbol("b", positive=True)
                  * w**2 / 2, physical_parameters=[a, sp.Symbol("b", positive=True)],
                  physical_nominal={a: 2, sp.Symbol("b", positive=True): 3})
    assert phys.physical.document()["base_nominal"] == {"theta_1": "6"}


def test_layout_map_is_plain_data_and_checked() -> None:
    """runtime/physical.py: the map is evaluated exactly; malformed maps name the item."""
    from fractions import Fraction

    from elsync.runtime.physical import LayoutMapError, parse

    base = ("theta_1", "theta_2")
    doc = {"physical": ["m", "c"], "base": list(base),
           "expressions": {"theta_1": "c**2*m", "theta_2": "m/c"},
           "terms": {"theta_1": [{"coeff": "1", "powers": {"c": 2, "m": 1}}],
                     "theta_2": [{"coeff": "1/3", "powers": {"m": 1, "c": -1}}]}}
    pm = parse(doc, base)
    got = pm.to_base(np.array([0.1, 0.3]))
    want = [float(Fraction(0.3) ** 2 * Fraction(0.1)), float(Fraction(0.1) / 3 / Fraction(0.3))]
    assert got.tolist() == want
    with pytest.raises(ValueError, match="c = 0"):
        pm.to_base(np.array([1.0, 0.0]))
    assert parse(None, base) is None
    assert parse({**doc, "terms": None}, base).terms is None
    with pytest.raises(ValueError, match="not polynomials"):
        parse({**doc, "terms": None}, base).to_base(np.array([1.0, 1.0]))
    bad_terms = [
        ({"theta_1": [{"coeff": "2**9", "powers": {}}], "theta_2": []}, "theta_1\\[0\\]"),
        ({"theta_1": [{"coeff": "1", "powers": {"x": 1}}], "theta_2": []}, "powers.x"),
        ({"theta_1": [{"coeff": "1", "powers": {"m": True}}], "theta_2": []}, "powers.m"),
        ({"theta_1": [{"coeff": "1/0", "powers": {}}], "theta_2": []}, "zero denominator"),
        ({"theta_1": []}, "one entry per base"),
    ]
    for terms, match in bad_terms:
        with pytest.raises(LayoutMapError, match=match):
            parse({**doc, "terms": terms}, base)
    for bad, match in (({**doc, "base": ["theta_2", "theta_1"]}, "base"),
                       ({**doc, "physical": ["m", "m"]}, "distinct"),
                       ({**doc, "physical": ["m", "theta_1"]}, "shares names"),
                       ({**doc, "expressions": {}}, "expressions"), ([1], "object")):
        with pytest.raises(LayoutMapError, match=match):
            parse(bad, base)


def test_malformed_map_in_a_layout_is_a_typed_error(arm: Path, tmp_path: Path) -> None:
    import shutil

    from elsync.runtime.system import load_system

    copy = tmp_path / "PhysArm"
    shutil.copytree(arm, copy)
    lay = json.loads((copy / "layout.json").read_text())
    lay["physical_parameters"]["terms"]["theta_1"][0]["powers"] = {"__import__('os')": 1}
    (copy / "layout.json").write_text(json.dumps(lay))
    with pytest.raises(E.SystemNotFoundError, match="physical_parameters"):
        load_system(copy)
