"""The exact ring of the Lyapunov proofs (derive/exact/ring.py) and the bounded decisions built on
it (derive/proofs/certificate.py): every operation against SymPy, budgets that end in
`undecided`."""

from __future__ import annotations

import random
from fractions import Fraction

import pytest
import sympy as sp

from elsync.derive.exact.algebra import decide_zero, ring_identity
from elsync.derive.exact.ring import BudgetExceeded, ExponentOverflow, Ring
from elsync.derive.proofs import certificate, lyapunov
from elsync.derive.proofs.certificate import Loop, gradient

x, y, z = sp.symbols("x y z", real=True)
g = sp.Symbol("g", positive=True)


def _random_poly(rng: random.Random, symbols, terms: int) -> sp.Expr:
    return sp.Add(
        *[
            sp.Rational(rng.randint(-9, 9), rng.randint(1, 5))
            * sp.Mul(*[s ** rng.randint(0, 3) for s in symbols])
            for _ in range(terms)
        ]
    )


def test_arithmetic_matches_sympy() -> None:
    rng = random.Random(3)
    a, b = _random_poly(rng, (x, y, z), 12), _random_poly(rng, (x, y, z), 9)
    R = Ring()
    pa, pb = R.conv(a), R.conv(b)
    assert sp.expand(R.expr(pa * pb) - a * b) == 0
    assert sp.expand(R.expr(pa + pb) - (a + b)) == 0
    assert sp.expand(R.expr(pa - pb) - (a - b)) == 0
    assert sp.expand(R.expr(pa**3) - a**3) == 0
    assert sp.expand(R.expr(pa.diff(R.index[y])) - sp.diff(a, y)) == 0
    grads = gradient(R, pa, [x, z])
    assert sp.expand(R.expr(grads[x]) - sp.diff(a, x)) == 0
    assert sp.expand(R.expr(grads[z]) - sp.diff(a, z)) == 0


def test_clearing_decides_rational_identities() -> None:
    R = Ring()
    b = 1 + x**2 + y**2
    holds = R.conv(x / b + y**2 / (g * b) - (g * x + y**2) / (g * b))
    assert R.is_zero(holds)
    fails = R.conv(x / b - x / (1 + x**2))
    assert not R.is_zero(fails)
    c, D = R.clear(R.conv(x / g**2 + 1 / g))
    assert sp.simplify(R.expr(c) / D - (x / g**2 + 1 / g)) == 0
    assert ring_identity(sp.sin(x) / b - sp.sin(x) * (1 + x**2 + y**2) / b**2)
    assert not ring_identity(sp.sin(x) ** 2 + sp.cos(x) ** 2 - 1)  # needs the trig relation
    assert decide_zero(sp.sin(x) ** 2 + sp.cos(x) ** 2 - 1).holds is True  # which decide_zero has


@pytest.mark.parametrize("terms", [40, 3000])
def test_exact_and_modular_evaluation(terms: int) -> None:
    """Both evaluation paths (term loop, NumPy columns above 2000 terms) are exact, and the
    modular value is the exact value's residue."""
    rng = random.Random(terms)
    symbols = sp.symbols("a0:12", real=True)
    e = _random_poly(rng, symbols, terms)
    R = Ring()
    p = R.conv(e)
    vals = {k: Fraction(rng.randint(-9, 9), rng.randint(1, 9)) for k in range(len(R.gens))}
    exact = R.evaluate(p, vals)
    sub = {s: sp.Rational(v.numerator, v.denominator) for s, v in
           ((R.gens[k], v) for k, v in vals.items())}
    assert sp.Rational(exact.numerator, exact.denominator) == e.xreplace(sub)
    prime = certificate.PRIMES[0]
    assert R.evaluate_mod(p, vals, prime) == exact.numerator * pow(
        exact.denominator, prime - 2, prime
    ) % prime


def test_work_budget_and_exponent_overflow() -> None:
    R = Ring(max_work=50)
    p = R.conv(sum(x**k * y for k in range(10)))
    with pytest.raises(BudgetExceeded):
        _ = p * p
    with pytest.raises(ExponentOverflow):
        Ring().conv(x**200)


def test_chain_rule_through_functions_and_inverses() -> None:
    """d/dq through sin/cos, 1/b(q) and a placeholder W(q) with its Derivative generator."""
    q = sp.Symbol("q", real=True)
    W = sp.Function("W")(q)
    loop = Loop(sp.zeros(2, 1), sp.zeros(2, 2), sp.zeros(2, 2))
    R = loop.ring
    expr = sp.sin(2 * q) * x / (1 + q**2) + W * sp.cos(q)
    p = R.conv(expr)
    loop._rules[(R.gen_index(W), q)] = R.gen(sp.Derivative(W, q))
    d = R.expr(loop.total_diff(p, q))
    assert sp.simplify(d - sp.diff(expr, q)) == 0


def test_theorem_budget_gives_undecided(derived, monkeypatch) -> None:
    """Over its work budget a theorem is undecided, with the reason and the budget named."""
    der = derived("spacecraft")
    regs = {k: der.regressors[k] for k in ("M", "C", "G")}
    monkeypatch.setattr(certificate, "MAX_WORK", 100)
    plain, injected = lyapunov.theorem_1_pair(der.own, regs)
    for r in (plain, injected):
        assert r.decision.holds is None
        assert "budget" in r.decision.why and "max_work = 100" in r.decision.why
        assert r.decision.budget["max_work"] == 100 and r.decision.budget["reached"] > 100
        assert all(d.holds is None for d in r.parts.values())


def test_placeholder_parts_are_sampled_not_proved(derived) -> None:
    """With M(q) the parts that need W M = I are undecided (exact zero at points), the weights'
    part fails with an exact witness, and the injection equals the cross term in free W."""
    t1 = derived("planar_arm2").checks["theorem_1_with_injection"]
    assert t1.parts["state_dependent_weights"].holds is False
    assert t1.parts["state_dependent_weights"].witness is not None
    assert t1.parts["adaptation"].holds is None
    assert "undecided" in t1.parts["adaptation"].why
    assert "(proved)" in t1.parts["injection"].why


def test_budget_reaches_derivation_json(derived, monkeypatch) -> None:
    """The work budget of an undecided theorem is data in derivation.json (and null when the
    check decided)."""
    from elsync.derive import report

    der = derived("spacecraft")
    regs = {k: der.regressors[k] for k in ("M", "C", "G")}
    decided, _ = lyapunov.theorem_1_pair(der.own, regs)
    assert report._decision_json(decided.decision)["budget"] is None
    monkeypatch.setattr(certificate, "MAX_WORK", 100)
    stopped, _ = lyapunov.theorem_1_pair(der.own, regs)
    entry = report._decision_json(stopped.decision)
    assert entry["holds"] is None and entry["budget"]["max_work"] == 100
    assert entry["budget"]["reached"] > 100


def test_integer_coefficients_over_one_denominator() -> None:
    """Poly keeps integer numerators over one reduced denominator through every operation."""
    R = Ring()
    a = R.conv(x / 2 + y / 3)
    b = R.conv(x / 6 - 1)
    assert a.d == 6 and all(isinstance(c, int) for c in a.t.values())
    s = a + b  # lcm of the denominators
    assert sp.expand(R.expr(s) - (x / 2 + y / 3 + x / 6 - 1)) == 0
    p = a * b
    assert all(isinstance(c, int) for c in p.t.values())
    assert sp.expand(R.expr(p) - (x / 2 + y / 3) * (x / 6 - 1)) == 0
    q = R.conv(2 * x / 3) * R.conv(sp.Rational(3, 2))  # 2/3 * 3/2: reduced to d = 1
    assert q.d == 1 and q.t == {1 << (8 * R.index[x]): 1}
    assert sp.expand(R.expr(a.scale(Fraction(3, 5))) - sp.Rational(3, 5) * (x / 2 + y / 3)) == 0
    assert (a - a).d == 1 and not (a - a)
    from elsync.derive.exact.polynomial import Poly

    c = Poly.of(R, {0: Fraction(1, 4), 1: Fraction(1, 6)})
    assert c.d == 12 and c.t == {0: 3, 1: 2} and c.coeff(0) == Fraction(1, 4)


def test_symengine_conversion_keeps_assumptions_and_forms() -> None:
    """The memoized SymPy <-> SymEngine conversion gives SymPy's own result (srepr), symbols with
    their assumptions, on a large expression with a shared denominator."""
    import symengine as se

    from elsync.derive.exact.algebra import expand, from_symengine, to_symengine

    J = sp.Symbol("J", positive=True)
    base = 1 + x**2 + y**2
    e = sum((J * x**k * sp.sin(y) - y**k / 3) / base**4 for k in range(6)) + sp.Function("W")(x)
    E = se.expand(to_symengine(e))
    assert E == se.expand(se.sympify(e))
    ref = sp.sympify(E).xreplace({sp.Symbol("J"): J, sp.Symbol("x"): x, sp.Symbol("y"): y})
    out = from_symengine(E, {J, x, y})
    assert sp.srepr(out) == sp.srepr(ref)
    assert J in out.free_symbols and sp.Symbol("J") not in out.free_symbols
    assert sp.srepr(expand(e)) == sp.srepr(ref)
