"""Evaluation of a sum of products factor by factor (derive/exact/products.py): the same exact and
modular values as the expanded polynomial, also for its restrictions to terms with or without
given generators."""

from __future__ import annotations

import random
from fractions import Fraction

import sympy as sp

from elsync.derive.exact.products import Products
from elsync.derive.exact.ring import Ring

x, y, z, u = sp.symbols("x y z u", real=True)
PRIME = 2147483629


def _poly(rng: random.Random, terms: int) -> sp.Expr:
    return sp.Add(*[sp.Rational(rng.randint(-9, 9), rng.randint(1, 4))
                    * x ** rng.randint(0, 3) * y ** rng.randint(0, 2) * z ** rng.randint(0, 2)
                    * u ** rng.randint(0, 1) for _ in range(terms)])


def test_products_evaluate_like_the_expanded_sum() -> None:
    rng = random.Random(5)
    R = Ring()
    pairs, total = [], R.zero()
    for k in (1, -2, 3):
        a, b = R.conv(_poly(rng, 30)), R.conv(_poly(rng, 25))
        pairs.append((k, a, b))
        total.accumulate((a * b).scale(k))
    plan = Products(R, pairs)
    vals = {R.index[s]: Fraction(rng.randint(-9, 9), rng.randint(1, 9)) for s in (x, y, z, u)}
    exact = R.evaluate(total, vals)
    assert exact != 0 and plan.exact(vals) == exact
    residue = exact.numerator * pow(exact.denominator, PRIME - 2, PRIME) % PRIME
    assert plan.mod(vals, PRIME) == residue
    mask = R.mask([u])
    for present in (True, False):
        part = total.select(mask, present)
        sub = plan.restricted(mask, present)
        assert sub.exact(vals) == R.evaluate(part, vals) != 0
    missing = dict(vals)
    del missing[R.index[z]]
    assert plan.exact(missing) is None  # a factor holds z: no value, never a guess


def test_term_by_term_residue_matches_the_vectorized_one() -> None:
    from elsync.derive.exact.evaluation import modular, modular_terms, residues

    rng = random.Random(9)
    R = Ring()
    p = R.conv(_poly(rng, 300))
    vals = {R.index[s]: Fraction(rng.randint(-9, 9), rng.randint(1, 9)) for s in (x, y, z, u)}
    assert modular_terms(R, p, residues(vals, PRIME), PRIME) == modular(p, vals, PRIME)
    bad = dict(vals)
    bad[R.index[x]] = Fraction(1, PRIME)  # a denominator that vanishes modulo the prime
    assert modular_terms(R, p, residues(bad, PRIME), PRIME) is None
