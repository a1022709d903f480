"""``elsync derive SYSTEM --regroup`` (issue 23): linear but non-identifiable parameters regrouped
into base parameters (derive/mechanics/regroup.py), recorded, cached and re-checked as such."""

from __future__ import annotations

import json
import random
import subprocess
import sys
import textwrap

import pytest
import sympy as sp

from elsync.derive import pipeline, systems, treecheck
from elsync.derive.errors import SystemDefinitionError
from elsync.derive.mechanics.regroup import regrouped
from elsync.derive.regressors.base_parameters import identifiability

TOY = textwrap.dedent('''
    """A pendulum whose inertia is written as two parameters L cannot tell apart."""
    import sympy as sp

    DESCRIPTION = "pendulum with a split inertia (a + b): rank 2 of 3"
    q = (sp.Symbol("q", real=True),)
    qd = (sp.Symbol("qd", real=True),)
    a, b, c = sp.symbols("a b c", positive=True)
    parameters = (a, b, c)
    lagrangian = (a + b) * qd[0] ** 2 / 2 - c * (1 - sp.cos(q[0]))
    nominal = {a: 0.5, b: 0.25, c: 2}
''')


def _value(expr: sp.Expr, point: dict) -> sp.Float:
    return sp.N(expr.xreplace(point), 60)


@pytest.mark.parametrize("name", ["planar_arm2", "pendulum", "spacecraft"])
def test_the_regrouping_is_minimal_and_the_same_lagrangian(name):
    spec = systems.load(name)
    out = regrouped(spec)
    rank = identifiability(spec.lagrangian, spec.parameters).rank
    if rank == len(spec.parameters):
        assert out is spec
        return
    assert len(out.parameters) == rank < len(spec.parameters)
    assert identifiability(out.lagrangian, out.parameters).rank == rank
    assert out.physical is not None
    theta = dict(zip(out.parameters, out.physical.expressions, strict=True))
    rng = random.Random(7)
    for _ in range(5):  # L(q, qd; p) = L_base(q, qd; theta(p)) at random points, 60 digits
        point = {s: sp.Rational(rng.randint(-300, 300), 97)
                 for s in (*spec.q, *spec.qd, *spec.parameters)}
        base = {t: e.xreplace(point) for t, e in theta.items()}
        here = {**{s: point[s] for s in (*spec.q, *spec.qd)}, **base}
        assert abs(_value(spec.lagrangian, point) - _value(out.lagrangian, here)) < 1e-45
    assert out.nominal == out.physical.to_base(spec.nominal)


def test_a_parameter_named_like_a_base_parameter_is_refused():
    q, qd = sp.Symbol("q", real=True), sp.Symbol("qd", real=True)
    t1, t2 = sp.symbols("theta_1 theta_2", positive=True)
    from elsync.derive.mechanics.model import SystemSpec

    spec = SystemSpec("clash", "", "lagrangian", (q,), (qd,), (t1, t2),
                      (t1 + t2) * qd**2 / 2, {t1: sp.Integer(1), t2: sp.Integer(1)})
    with pytest.raises(SystemDefinitionError, match="theta_1 is also the name of a base"):
        regrouped(spec)


def test_derive_with_regroup_end_to_end(tmp_path):
    module = tmp_path / "splitpend.py"
    module.write_text(TOY)
    out = tmp_path / "gen"
    cmd = [sys.executable, "-m", "elsync", "derive", str(module), "--out", str(out), "-q"]
    plain = subprocess.run(cmd, capture_output=True, text=True)
    assert plain.returncode == 0, plain.stderr
    assert "not identifiable" in plain.stdout and "--regroup" in plain.stdout
    tree = out / "splitpend"
    assert json.loads((tree / "layout.json").read_text())["parameters"] == ["a", "b", "c"]
    grouped = subprocess.run([*cmd, "--regroup"], capture_output=True, text=True)
    assert grouped.returncode == 0, grouped.stderr
    assert "up to date" not in grouped.stdout  # another choice: derived again
    assert "regrouped: 3 parameters -> 2 base parameters" in grouped.stdout
    assert "not identifiable" not in grouped.stdout
    layout = json.loads((tree / "layout.json").read_text())
    assert layout["parameters"] == ["theta_1", "theta_2"]
    assert layout["physical_parameters"]["physical"] == ["a", "b", "c"]
    assert json.loads((tree / "manifest.json").read_text())["regroup"] is True
    again = subprocess.run([*cmd, "--regroup"], capture_output=True, text=True)
    assert "up to date" in again.stdout
    seen = {}

    def record(system, into, **kw):  # what check-tree would regenerate with
        seen.update(kw, system=system)
        raise KeyboardInterrupt

    real = pipeline.run
    pipeline.run = record
    try:
        with pytest.raises(KeyboardInterrupt):
            treecheck.regenerate(tree, tmp_path / "fresh")
    finally:
        pipeline.run = real
    assert seen["regroup"] is True and seen["precision"] == "both"
    res = pipeline.run(str(module), out)  # without the option: the user's parameters again
    assert not res.cached and [str(p) for p in res.derivation.spec.parameters] == ["a", "b", "c"]
