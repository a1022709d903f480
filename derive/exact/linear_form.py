"""The linear-in-parameters split E = sum_k theta_k E_k computed in the exact ring.

Every entry of E is converted into the ring of :mod:`derive.exact.ring`; each generator is a
parameter (a symbol of p) or a state function (no symbol of p: state symbols, sin/cos of states, 1/b
for a state denominator b). A term's packed monomial then splits into its parameter monomial (theta)
and its state monomial by one mask, so grouping the terms by theta is integer work, with no
SymPy expansion. :func:`groups` returns the merged groups the way
:func:`derive.regressors.regressor.factorize` forms them (coefficient matrices equal up to a number
merged, theta sorted by SymPy's default sort key, numbers moved into the entries), or None when the
entries are outside that case (a parameter denominator, a factor mixing parameters and state, a
parameter-free term): :mod:`derive.regressors.regressor` then uses SymPy, which also names the
refusal.

Polynomial entries come back as SymPy's expanded form (the same expressions as SymPy's
expansion); an entry with state denominators as its expanded numerator over the factored
denominator prod_b b^K (not expanded into one large polynomial).
"""

from __future__ import annotations

from fractions import Fraction

import sympy as sp

from .polynomial import BITS, FIELD, BudgetExceeded, ExponentOverflow, Poly
from .ring import Ring

Groups = list[list]  # [theta_k (SymPy), {(row, col): entry of E_k (SymPy)}]


def _key(p: Poly) -> tuple:
    """A canonical hashable form of p (equal values, equal keys)."""
    q = p.scale(1)  # reduced: gcd of the numerators and the denominator removed
    return q.d, tuple(sorted(q.t.items()))


def _parameter_mask(R: Ring, params: set[sp.Symbol]) -> int | None:
    """Packed mask (whole fields) of the parameter generators; None when a generator mixes
    parameters and state or a denominator base holds a parameter."""
    mask = 0
    for k, g in enumerate(R.gens):
        used = R.bases[k].free_symbols if k in R.bases else g.free_symbols
        if not used & params:
            continue
        if k in R.bases or not used <= params or not g.is_Symbol:
            return None  # a parameter denominator or a mixed / applied factor: SymPy decides
        mask |= FIELD << (BITS * k)
    return mask


def groups(E: sp.MatrixBase, parameters: tuple[sp.Symbol, ...]) -> Groups | None:
    """The theta groups of E (see the module docstring), or None outside the ring's case."""
    R = Ring()
    params = set(parameters)
    polys: dict[tuple[int, int], Poly] = {}
    try:
        for r in range(E.rows):
            for c in range(E.cols):
                e = sp.sympify(E[r, c])
                if e != 0:
                    polys[(r, c)] = R.conv(e)
    except (TypeError, ExponentOverflow, BudgetExceeded):
        return None
    pmask = _parameter_mask(R, params)
    if pmask is None:
        return None
    by_theta: dict[int, dict[tuple[int, int], Poly]] = {}
    for rc, p in polys.items():
        split: dict[int, dict[int, int]] = {}
        for m, c in p.t.items():
            theta = m & pmask
            if not theta:
                return None  # a parameter-free term: SymPy names it
            split.setdefault(theta, {})[m - theta] = c
        for theta, t in split.items():
            by_theta.setdefault(theta, {})[rc] = Poly(R, t, p.d)
    merged: dict[tuple, list] = {}
    for theta, entries in by_theta.items():
        first = entries[min(entries)]
        # SymPy's as_coeff_Mul: the number of a single term, 1 for a sum
        scale = Fraction(next(iter(first.t.values())), first.d) if len(first) == 1 else Fraction(1)
        normal = {rc: x.scale(1 / scale) for rc, x in entries.items()}
        key = tuple(sorted((rc, _key(x)) for rc, x in normal.items()))
        t_expr = _rational(scale) * R.expr(Poly(R, {theta: 1}))
        if key in merged:
            merged[key][0] += t_expr
        else:
            merged[key] = [t_expr, normal]
    out = sorted(merged.values(), key=lambda g: sp.default_sort_key(g[0].as_coeff_Mul()[1]))
    for group in out:
        scale, theta = sp.factor_terms(group[0]).as_coeff_Mul()
        k = Fraction(int(scale.p), int(scale.q))
        group[0] = theta
        group[1] = {rc: _entry(R, x.scale(k)) for rc, x in group[1].items()}
    return out


def _rational(v: Fraction) -> sp.Rational:
    return sp.Rational(v.numerator, v.denominator)


def _entry(R: Ring, p: Poly) -> sp.Expr:
    """p as SymPy: expanded when polynomial, else expanded numerator over prod_b b^K."""
    if not R.used(p) & set(R.bases):
        return R.expr(p)
    c, D = R.clear(p)
    return R.expr(c) / D
