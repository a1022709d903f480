"""Exact algebra helpers: tidy forms, fraction-free inverses and decisions of identities.

An identity expr == 0 is decided in two exact steps: evaluation at random rational points (a
non-zero value is an exact certificate that the identity fails, kept as the witness), then
symbolic normalisation (expand, then cancel) to prove it holds.

Expansion and exact evaluation run in SymEngine (C++; 10-100x faster than SymPy on the large
sums of the proofs); rational functions are normalised in SymPy's sparse rational-function field.
SymEngine drops SymPy's assumptions, so results are mapped back onto the original symbols.
"""

from __future__ import annotations

import random
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import symengine as se
import sympy as sp
from sympy import QQ
from sympy.polys.fields import field

from .conversion import _to_symengine, from_symengine, to_symengine
from .determinant import inverse  # noqa: F401  (M^-1 = A / d, read as algebra.inverse)
from .ring import BudgetExceeded, ExponentOverflow, Ring


def has_symbolic_denominator(e: sp.Expr) -> bool:
    """True when e has a negative power of a non-constant base (a rational function)."""
    return any(p.exp.is_negative and p.base.free_symbols for p in e.atoms(sp.Pow))


_has_symbolic_denominator = has_symbolic_denominator


def expand(e: sp.Expr) -> sp.Expr:
    """``sp.expand`` (multinomial expansion; sin/cos of sums stay atoms), computed in SymEngine."""
    e = sp.sympify(e)
    if e.is_Atom:
        return e
    E, symbols = _to_symengine(e)
    return from_symengine(se.expand(E), symbols.values())


def is_zero_polynomial(e: sp.Expr) -> bool:
    """True when the expansion of ``e`` (no symbolic denominators) is identically 0, with
    sin/cos atoms as independent generators (so True proves e == 0)."""
    return se.expand(to_symengine(e)) == 0


def symbol_vector(prefix: str, n: int) -> sp.Matrix:
    """Column of n real symbols prefix_1 .. prefix_n."""
    return sp.Matrix(sp.symbols(f"{prefix}_1:{n + 1}", real=True))


def rational_normal(e: sp.Expr) -> sp.Expr:
    """Exact normal form num/den (both expanded, gcd removed) of a rational function, computed in
    a sparse rational-function field over QQ; applied functions (sin, cos, placeholders) are
    treated as independent generators. Much faster than ``sp.cancel`` on large sums."""
    e = sp.sympify(e)
    funcs = sorted(e.atoms(sp.Function), key=sp.default_sort_key)
    dummies = {f: sp.Dummy(f"g{k}") for k, f in enumerate(funcs)}
    plain = e.xreplace(dummies) if dummies else e
    if plain.atoms(sp.Function) or any(
        not p.exp.is_Integer for p in plain.atoms(sp.Pow) if p.base.free_symbols
    ):
        return sp.cancel(e)
    gens = sorted(plain.free_symbols, key=sp.default_sort_key)
    if not gens:
        return sp.nsimplify(plain)
    K = field(gens, QQ)[0]
    try:
        value = _over_common_denominator(e, funcs, gens, dummies, K).as_expr()
    except _NotPolynomial:
        value = K.from_expr(plain).as_expr()
    back = {d: f for f, d in dummies.items()}
    return value.xreplace(back) if back else value


class _NotPolynomial(Exception):
    """A term :func:`_over_common_denominator` does not take (the caller uses SymPy's field)."""


def _over_common_denominator(
    e: sp.Expr, funcs: list[sp.Expr], gens: list[sp.Symbol], dummies: dict, K: Any
) -> Any:
    """The element of the rational-function field ``K`` (generators ``gens``: the symbols of
    ``e`` and a Dummy per applied function of ``funcs``) equal to ``e``, formed with ONE
    cancellation: SymEngine expands ``e`` and groups its terms by denominator (products of powers
    of polynomials); the numerator over the least common multiple of those powers is summed in
    the polynomial ring and reduced against it by a single gcd. SymPy's ``K.from_expr`` cancels
    after every addition of the sum instead (each a multivariate gcd of the growing partial sum:
    minutes for the explicit-inverse residuals of a 3D arm, issue 23). The field's reduced form
    is canonical, so the value is the one ``K.from_expr`` gives.

    Raises:
        _NotPolynomial: a term is not a rational polynomial over such denominators.
    """
    # plain symbols for the functions (SymEngine re-signs sin(a - b): keep it away from them)
    names = {g.name for g in gens if not isinstance(g, sp.Dummy)}
    if len(names) != sum(1 for g in gens if not isinstance(g, sp.Dummy)):
        raise _NotPolynomial  # two symbols share a name (SymEngine would merge them)
    stand = {f: sp.Symbol(f"_rn_g{k}") for k, f in enumerate(funcs)}
    index: dict[str, int] = {g.name: k for k, g in enumerate(gens) if not isinstance(g, sp.Dummy)}
    for f, s in stand.items():
        if s.name in index:
            raise _NotPolynomial
        index[s.name] = gens.index(dummies[f])
    E = se.expand(to_symengine(e.xreplace(stand) if stand else e))
    R = K.ring
    n = len(gens)

    def poly(p: se.Basic) -> Any:
        out: dict[tuple[int, ...], Any] = {}
        for t in p.args if isinstance(p, se.Add) else (p,):
            coeff, exps = QQ(1), [0] * n
            for f in t.args if isinstance(t, se.Mul) else (t,):
                if f.is_Number:
                    if not f.is_Rational:
                        raise _NotPolynomial
                    num, den = f.get_num_den()
                    coeff *= QQ(int(num), int(den))
                    continue
                base, k = (f.args[0], f.args[1]) if isinstance(f, se.Pow) else (f, se.Integer(1))
                if type(base) is not se.Symbol or not k.is_Integer or int(k) < 1:
                    raise _NotPolynomial
                exps[index[base.name]] += int(k)
            key = tuple(exps)
            out[key] = out.get(key, QQ(0)) + coeff
        return R.from_dict({m: c for m, c in out.items() if c})

    groups, need = _denominator_groups(E, strict=True)
    bases = {b: poly(se.expand(b)) for b in need}
    numer, denom = R.zero, R.one
    for b, k in need.items():
        denom = denom * bases[b] ** k
    for key, nums in groups.items():
        powers = dict(key)
        part = poly(se.expand(se.Add(*nums)))
        for b, k in need.items():
            if k - powers.get(b, 0):
                part = part * bases[b] ** (k - powers.get(b, 0))
        numer = numer + part
    return K.new(numer, denom)


def tidy(e: sp.Expr) -> sp.Expr:
    """A compact canonical form: expand polynomials (also in sin/cos), normalise rational ones."""
    e = sp.sympify(e)
    if _has_symbolic_denominator(e):
        return rational_normal(e)
    return expand(e)


@dataclass(frozen=True)
class Decision:
    """Outcome of deciding ``expr == 0``.

    holds: True (proved symbolically), False (a rational point gives a non-zero value),
    None (undecided within the budget). ``residual`` is the normalised expression (or None when
    too large to keep), ``witness`` the exact non-zero value found, if any, ``why`` the reason and
    ``budget`` ({"max_work": term products allowed, "reached": term products used}) when the
    check was stopped by its work budget.
    """

    holds: bool | None
    residual: sp.Expr | None
    witness: sp.Expr | None = None
    why: str = ""
    budget: dict[str, int] | None = None  # the work budget an undecided check went over


class Point:
    """An exact random point: rationals for plain symbols, and for angles (symbols that appear
    inside sin/cos) a rational (cos, sin) pair on the unit circle, so that every sin/cos of an
    integer combination of angles has an exact rational value. An angle that also appears outside
    sin/cos stays a symbol: the value is then a polynomial in it, and a non-zero polynomial is
    non-zero at some angle + 2 pi k, which has the same sin and cos (still an exact certificate)."""

    def __init__(
        self, symbols: Iterable[sp.Symbol], angles: Iterable[sp.Symbol], rng: random.Random
    ) -> None:
        self.values: dict[sp.Symbol, sp.Rational] = {}
        self.circle: dict[sp.Symbol, tuple[sp.Rational, sp.Rational]] = {}
        for a in sorted(set(angles), key=sp.default_sort_key):
            t = sp.Rational(rng.randint(-20, 20), 13)
            self.circle[a] = ((1 - t**2) / (1 + t**2), 2 * t / (1 + t**2))
        for s in sorted(set(symbols) - set(self.circle), key=sp.default_sort_key):
            if s.is_positive:
                self.values[s] = sp.Rational(rng.randint(1, 20), 7)
            else:
                self.values[s] = sp.Rational(rng.randint(-20, 20), 11)

    def _trig(self, f: sp.Expr) -> sp.Rational:
        return self._trig_of(isinstance(f, sp.cos), f.args[0], f)

    def _trig_of(self, cosine: bool, argument: sp.Expr, f: object) -> sp.Rational:
        """cos (``cosine``) or sin of ``argument``, an integer combination of the angles, exactly
        (``f`` names it in an error)."""
        arg = sp.expand(argument)
        re, im = sp.Integer(1), sp.Integer(0)
        for term, k in arg.as_coefficients_dict().items():
            if term not in self.circle or not k.is_integer:
                raise ValueError(f"cannot evaluate {f} exactly")
            c, s = self.circle[term]
            if k < 0:
                s = -s
            for _ in range(abs(int(k))):
                re, im = re * c - im * s, re * s + im * c
        return re if cosine else im

    def substitution(self, expr: sp.Expr | sp.MatrixBase) -> dict[se.Basic, se.Basic]:
        """SymEngine substitution that gives ``expr`` its exact value at this point.

        The sin/cos keys are taken from ``expr``'s SymEngine form itself: SymEngine writes
        sin(t1 - t2) as -sin(-t1 + t2), so keys built from the SymPy atoms would not match
        (a double pendulum in absolute angles)."""
        trig = {f: self._trig(f) for f in expr.atoms(sp.sin, sp.cos) if f.free_symbols}
        out = {se.sympify(f): se.sympify(v) for f, v in trig.items()}
        entries = list(expr) if isinstance(expr, sp.MatrixBase) else [expr]
        # back from SymEngine a symbol loses its assumptions: find the angles by name
        by_name = {sp.Symbol(a.name): a for a in self.circle}
        for e in entries:
            for f in se.sympify(e).atoms(se.sin, se.cos):
                if f not in out and f.free_symbols:
                    # the argument alone (SymPy would re-sign sin(-t1 + t2))
                    arg = sp.sympify(f.args[0]).xreplace(by_name)
                    out[f] = se.sympify(self._trig_of(isinstance(f, se.cos), arg, f))
        out.update({se.sympify(s): se.sympify(v) for s, v in self.values.items()})
        return out

    def evaluate(self, expr: sp.Expr | sp.MatrixBase) -> sp.Expr | sp.MatrixBase:
        """The exact value of ``expr`` (a number, or a matrix of numbers) at this point; symbols
        without a value stay (SymEngine substitution, SymPy result)."""
        sub = self.substitution(expr)
        if isinstance(expr, sp.MatrixBase):
            vals = [_substituted(e, sub) for e in expr]
            return sp.Matrix(expr.rows, expr.cols, vals)
        return _substituted(expr, sub)


def _substituted(e: sp.Expr, sub: dict[se.Basic, se.Basic]) -> sp.Expr:
    E, symbols = _to_symengine(e)
    return _value(E.subs(sub), symbols.values())


def _value(v: se.Basic, symbols: Iterable[sp.Symbol]) -> sp.Expr:
    """A SymEngine substitution result back in SymPy (``symbols``: the SymPy symbols it may
    hold); nan when a denominator vanished."""
    if v.is_Number:
        if v.is_Rational:
            num, den = v.get_num_den()
            return sp.Rational(int(num), int(den))
        if isinstance(v, se.RealDouble):
            return sp.Float(float(v))
        return sp.nan
    out = from_symengine(v, symbols)
    return out if out.is_finite is not False else sp.nan


def angles_of(expr: sp.Expr | sp.MatrixBase) -> set[sp.Symbol]:
    """Symbols that appear inside sin or cos in ``expr``."""
    out: set[sp.Symbol] = set()
    for f in expr.atoms(sp.sin, sp.cos):
        out |= f.free_symbols
    return out


def decide_zero(
    expr: sp.Expr,
    evaluate: Callable[[random.Random], sp.Expr] | None = None,
    *,
    points: int = 3,
    seed: int = 1,
    max_ops: int = 30_000,
    symbolic: bool = True,
) -> Decision:
    """Decide ``expr == 0`` exactly.

    Args:
        expr: the expression (may contain placeholders only ``evaluate`` can resolve).
        evaluate: returns the exact value of ``expr`` at a random point; by default the free
            symbols of ``expr`` are replaced by random rationals.
        points: how many random points to try before the symbolic proof.
        symbolic: attempt the symbolic proof (False when ``expr`` holds placeholders).
        max_ops: skip the symbolic proof above this expression size (result: undecided).
    """
    if symbolic and evaluate is None and ring_identity(expr):
        return Decision(True, sp.Integer(0))  # an exact identity: no point can refute it
    rng = random.Random(seed)
    for _ in range(points):
        if evaluate is None:
            value = Point(expr.free_symbols, angles_of(expr), rng).evaluate(expr)
        else:
            value = evaluate(rng)
        if value is sp.nan or value.has(sp.nan, sp.zoo):
            continue  # a denominator vanishes at this point: no information
        if not value.is_Rational:
            value = _normal(value)
        if value != 0:
            residual = expr
            if symbolic and sp.count_ops(expr) <= 1500:
                residual = _normal(expr)
            return Decision(False, residual, value, "non-zero at a random rational point")
    if not symbolic:
        return Decision(None, expr, None, "zero at random rational points; no symbolic form")
    if _has_symbolic_denominator(expr) and zero_over_common_denominator(expr):
        return Decision(True, sp.Integer(0))
    if sp.count_ops(expr) > max_ops:
        return Decision(None, expr, None, "zero at random rational points; too large to expand")
    r = _normal(expr)
    if r == 0:
        return Decision(True, sp.Integer(0))
    if r.atoms(sp.sin, sp.cos):
        # Zero at every point but not as a polynomial in independent sin/cos: reduce modulo
        # sin^2 + cos^2 = 1 per angle (a unique normal form) before calling it non-zero.
        reduced = trig_reduce(r)
        if reduced == 0:
            return Decision(True, sp.Integer(0), why="zero modulo sin^2 + cos^2 = 1")
        if reduced is None:
            why = "zero at random points; trigonometric normal form too large"
            return Decision(None, r, None, why)
    return Decision(False, r, None, "symbolic normal form is non-zero")


IDENTITY_WORK = 20_000_000  # term products for one ring identity proof (ring_identity)


def ring_identity(expr: sp.Expr, max_work: int = IDENTITY_WORK) -> bool:
    """True when expr is zero in the exact ring of :mod:`derive.exact.ring` (denominators cleared,
    sin/cos and other applied functions independent): a proof that expr == 0 wherever it is
    defined. False means only that this test did not prove it (not an identity in independent
    generators, not a polynomial expression, or over ``max_work`` term products)."""
    R = Ring(max_work)
    try:
        return R.is_zero(R.conv(expr))
    except (TypeError, BudgetExceeded, ExponentOverflow):
        return False


def trig_reduce(e: sp.Expr, max_ops: int = 5000) -> sp.Expr | None:
    """Normal form of a polynomial in sin/cos of integer combinations of angles modulo
    sin(a)^2 + cos(a)^2 = 1 (sin of every angle to degree <= 1); None above ``max_ops``."""
    if sp.count_ops(e) > max_ops or _has_symbolic_denominator(e):
        return None
    t = sp.expand(sp.expand_trig(e))
    angles = sorted(angles_of(t), key=sp.default_sort_key)
    S = {a: sp.Dummy(f"s_{a}") for a in angles}
    C = {a: sp.Dummy(f"c_{a}") for a in angles}
    plain = t.xreplace({sp.sin(a): S[a] for a in angles})
    plain = plain.xreplace({sp.cos(a): C[a] for a in angles})
    if plain.atoms(sp.sin, sp.cos):
        return None  # an argument that is not a plain angle after expand_trig
    if not angles:
        return sp.expand(plain)
    gens = [S[a] for a in angles] + [C[a] for a in angles]
    rels = [S[a] ** 2 + C[a] ** 2 - 1 for a in angles]
    _, rem = sp.reduced(plain, rels, *gens, order="lex")
    back = {S[a]: sp.sin(a) for a in angles} | {C[a]: sp.cos(a) for a in angles}
    return sp.expand(rem).xreplace(back)


def _denominator_groups(E: se.Basic, strict: bool
                        ) -> tuple[dict[frozenset, list[se.Basic]], dict[se.Basic, int]]:
    """The terms of the expanded ``E`` grouped by denominator: {frozenset((base, power)):
    numerators} and each base's largest power (the common multiple). ``strict``: a power that
    is not a positive integer is :class:`_NotPolynomial`."""
    groups: dict[frozenset, list[se.Basic]] = {}
    need: dict[se.Basic, int] = {}
    for t in E.args if isinstance(E, se.Add) else (E,):
        num, den = t.as_numer_denom()
        powers: dict[se.Basic, int] = {}
        for f in den.args if isinstance(den, se.Mul) else (den,):
            if f.is_Number:
                num = num / f
                continue
            base, k = (f.args[0], f.args[1]) if isinstance(f, se.Pow) else (f, se.Integer(1))
            if strict and (not k.is_Integer or int(k) < 1):
                raise _NotPolynomial
            powers[base] = powers.get(base, 0) + int(k)
        for b, k in powers.items():
            need[b] = max(need.get(b, 0), k)
        groups.setdefault(frozenset(powers.items()), []).append(num)
    return groups, need


def zero_over_common_denominator(expr: sp.Expr) -> bool:
    """True when ``expr`` (rational, denominators as products of powers) times a common multiple
    of its term denominators expands to 0 in SymEngine: a proof that expr == 0 wherever it is
    defined. False means only that this (cheap) test did not prove it."""
    E = se.expand(to_symengine(expr))
    if E == 0:
        return True
    groups, need = _denominator_groups(E, strict=False)
    total = se.Integer(0)
    for key, nums in groups.items():
        powers = dict(key)
        factor = se.Integer(1)
        for b, k in need.items():
            if k - powers.get(b, 0):
                factor = factor * b ** (k - powers.get(b, 0))
        part = se.expand(se.Add(*nums))
        if part != 0:
            total = total + se.expand(part * factor)
    return se.expand(total) == 0


def _normal(expr: sp.Expr) -> sp.Expr:
    """Exact normal form: expand (enough when terms cancel as they stand); rational functions that
    need cancellation via :func:`rational_normal`."""
    E, symbols = _to_symengine(expr)
    E = se.expand(E)
    if E == 0:
        return sp.Integer(0)
    r = from_symengine(E, symbols.values())
    if _has_symbolic_denominator(r):
        return rational_normal(expr)
    return r


def decide_matrix_zero(E: sp.MatrixBase, **kwargs: object) -> Decision:
    """Decide E == 0 entrywise; the residual is the matrix of normalised entries."""
    entries = []
    holds: bool | None = True
    witness = None
    why = ""
    for e in E:
        d = decide_zero(sp.sympify(e), **kwargs)  # type: ignore[arg-type]
        entries.append(d.residual if d.residual is not None else sp.nan)
        if d.holds is False:
            holds, witness, why = False, d.witness, d.why
        elif d.holds is None and holds is True:
            holds, why = None, d.why
    residual = sp.ImmutableMatrix(E.rows, E.cols, entries)
    return Decision(holds, residual, witness, why)
