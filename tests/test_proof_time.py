"""Bounded proof time (issue 23): the yaw-pitch URDF arm derives in seconds (it did not finish in
5 minutes), the committed systems keep their outcomes, the normal forms the fix uses are the ones
they replace, and a check over its time budget is undecided with the budget named, never a hang
or a traceback."""

from __future__ import annotations

import json
import os
import random
import subprocess
import sys
import time
from pathlib import Path

import pytest
import sympy as sp
from sympy import QQ
from sympy.polys.fields import field

from elsync.derive import budget as time_budget
from elsync.derive import systems
from elsync.derive.derivation import _budgeted
from elsync.derive.exact import algebra
from elsync.derive.mechanics import urdf
from elsync.derive.mechanics.lagrange import dynamics, trig_powers_reduced

ROOT = Path(__file__).resolve().parents[1]
ARM = ROOT / "tests" / "data" / "arm2_3d.urdf"
COMMITTED = sorted(p.parent.name for p in (ROOT / "generated").glob("*/derivation.json"))


def _field_form(e: sp.Expr) -> sp.Expr:
    """The normal form as SymPy's field builds it (what rational_normal computed before)."""
    funcs = sorted(e.atoms(sp.Function), key=sp.default_sort_key)
    dummies = {f: sp.Dummy(f"g{k}") for k, f in enumerate(funcs)}
    plain = e.xreplace(dummies)
    K = field(sorted(plain.free_symbols, key=sp.default_sort_key), QQ)[0]
    return K.from_expr(plain).as_expr().xreplace({d: f for f, d in dummies.items()})


def test_rational_normal_is_the_field_form() -> None:
    x, y = sp.symbols("x y", real=True)
    m = sp.Symbol("m", positive=True)
    q1, q2 = sp.symbols("q1 q2", real=True)
    atoms = [x, y, m, sp.sin(q1), sp.cos(q1), sp.sin(q1 - q2), sp.cos(q2), sp.Rational(3, 7)]
    rng = random.Random(3)

    def poly(k: int) -> sp.Expr:
        return sum((rng.randint(-5, 5) * sp.Mul(*[rng.choice(atoms)
                    for _ in range(rng.randint(0, 3))]) for _ in range(k)), sp.Integer(0))

    done = 0
    while done < 60:
        d1, d2 = poly(3), poly(2)
        if d1 == 0 or d2 == 0:
            continue
        e = poly(4) / d1 + poly(3) / d2**2 + poly(2) + poly(3) * d2 / (d1 * d2)
        assert algebra.rational_normal(e) == _field_form(e), e
        done += 1


def test_trig_powers_reduced() -> None:
    a, b, m = sp.Symbol("a", real=True), sp.Symbol("b", real=True), sp.Symbol("m", positive=True)
    L = m * (sp.sin(a) ** 2 * sp.cos(b) ** 2 + sp.cos(a) ** 2 * sp.cos(b) ** 2)
    assert trig_powers_reduced(L) == sp.expand(m * (1 - sp.sin(b) ** 2))
    plain = m * sp.cos(a) * sp.sin(b) ** 2 + a
    assert trig_powers_reduced(plain) is plain  # nothing to reduce: L itself (shipped systems)
    for name in systems.names():
        spec = systems.load(name)
        assert trig_powers_reduced(spec.lagrangian) is spec.lagrangian, name


def test_arm2_3d_derives_in_bounded_time() -> None:
    """Did not finish in 5 minutes (the explicit-inverse residual of Proposition 2 as printed,
    normalised with a gcd per addition); about 3 s idle on 2 cores now."""
    import elsync

    spec = urdf.system(ARM)
    assert not (dynamics(spec).M.free_symbols & {spec.q[0]})  # M independent of the yaw angle
    t = time.perf_counter()
    der = elsync.derive(spec)
    assert time.perf_counter() - t < 60
    holds = {k: c.holds for k, c in der.checks.items()}
    assert holds["M_symmetric"] and holds["skew_Mdot_minus_2C"]
    assert holds["regressor_M"] and holds["regressor_C"] and holds["regressor_G"]
    assert holds["proposition_1"] and holds["proposition_2"]
    assert holds["proposition_2_paper_D2"] is False  # G != 0: refuted at an exact point
    assert der.checks["proposition_2_paper_D2"].decision.witness is not None
    assert not any("time budget" in c.decision.why for c in der.checks.values())


@pytest.mark.parametrize("name", COMMITTED)
def test_committed_outcomes_unchanged(name: str, derived) -> None:
    """Every check (and every estimate structure's theorems) decides as the committed
    generated/<name>/derivation.json says."""
    data = json.loads((ROOT / "generated" / name / "derivation.json").read_text())
    der = derived(name)
    assert {k: c.holds for k, c in der.checks.items()} == {
        k: c["holds"] for k, c in data["checks"].items()}
    for s, table in der.structures.items():
        assert data["structures"]["failed"][s] == der.failed(structure=s), s
        for k, c in table.items():
            assert data["checks"][k]["structures"][s]["holds"] == c.holds, (s, k)


def test_over_the_budget_is_undecided_naming_it() -> None:
    b = time_budget.Budget(per_check=0.2, total=0)

    def hang() -> None:
        while True:
            time.sleep(0.01)

    t = time.perf_counter()
    d = _budgeted(b, "theorem_x", hang)
    assert time.perf_counter() - t < 5
    assert d.holds is None and "theorem_x" in d.why and "0.2 s per check" in d.why
    assert time_budget.CHECK_ENV in d.why and d.budget is not None
    spent = time_budget.Budget(per_check=0, total=1e-9)
    time.sleep(0.01)
    d = _budgeted(spent, "theorem_y", hang)
    assert d.holds is None and "not attempted" in d.why and time_budget.DERIVE_ENV in d.why


def test_limit_restores_an_outer_timer() -> None:
    import signal

    fired = []
    old = signal.signal(signal.SIGALRM, lambda *_: fired.append(1))
    try:
        signal.setitimer(signal.ITIMER_REAL, 0.5)
        with time_budget.limit(5):
            pass
        assert signal.getitimer(signal.ITIMER_REAL)[0] > 0
        time.sleep(0.8)
        assert fired == [1]
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def test_cli_over_budget_is_a_typed_refusal(tmp_path: Path) -> None:
    env = dict(os.environ, ELSYNC_CHECK_SECONDS="0.05")
    out = subprocess.run([sys.executable, "-m", "elsync", "derive", "spacecraft_full", "--out",
                          str(tmp_path), "--force", "--no-codegen", "-q"],
                         capture_output=True, text=True, env=env, timeout=300)
    text = out.stdout + out.stderr
    assert out.returncode == 1, text
    assert "Traceback" not in text
    assert "??   theorem_1 " in text and "ELSYNC_CHECK_SECONDS" in text
    assert "required checks did not hold" in text
