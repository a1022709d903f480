"""Exact algebra helpers: tidy forms, fraction-free inverses and decisions of identities.

An identity expr == 0 is decided in two exact steps: evaluation at random rational points (a
non-zero value is an exact certificate that the identity fails, kept as the witness), then
symbolic normalisation (expand, then cancel) to prove it holds.
"""

from __future__ import annotations

import random
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import sympy as sp
from sympy import QQ
from sympy.polys.fields import field


def _has_symbolic_denominator(e: sp.Expr) -> bool:
    return any(p.exp.is_negative and p.base.free_symbols for p in e.atoms(sp.Pow))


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
    value = K.from_expr(plain).as_expr()
    back = {d: f for f, d in dummies.items()}
    return value.xreplace(back) if back else value


def tidy(e: sp.Expr) -> sp.Expr:
    """A compact canonical form: expand polynomials (also in sin/cos), normalise rational ones."""
    e = sp.sympify(e)
    if _has_symbolic_denominator(e):
        return rational_normal(e)
    return sp.expand(e)


@dataclass(frozen=True)
class Decision:
    """Outcome of deciding ``expr == 0``.

    holds: True (proved symbolically), False (a rational point gives a non-zero value),
    None (undecided within the budget). ``residual`` is the normalised expression (or None when
    too large to keep), ``witness`` the exact non-zero value found, if any.
    """

    holds: bool | None
    residual: sp.Expr | None
    witness: sp.Expr | None = None
    why: str = ""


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
        arg = sp.expand(f.args[0])
        re, im = sp.Integer(1), sp.Integer(0)
        for term, k in arg.as_coefficients_dict().items():
            if term not in self.circle or not k.is_integer:
                raise ValueError(f"cannot evaluate {f} exactly")
            c, s = self.circle[term]
            if k < 0:
                s = -s
            for _ in range(abs(int(k))):
                re, im = re * c - im * s, re * s + im * c
        return re if isinstance(f, sp.cos) else im

    def evaluate(self, expr: sp.Expr | sp.MatrixBase) -> sp.Expr | sp.MatrixBase:
        """The exact value of ``expr`` (a number, or a matrix of numbers) at this point."""
        trig = {f: self._trig(f) for f in expr.atoms(sp.sin, sp.cos) if f.free_symbols}
        return expr.xreplace(trig).xreplace(self.values)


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
    rng = random.Random(seed)
    for _ in range(points):
        if evaluate is None:
            value = Point(expr.free_symbols, angles_of(expr), rng).evaluate(expr)
        else:
            value = evaluate(rng)
        if not value.is_Rational:
            value = _normal(value)
        if value != 0:
            residual = expr
            if symbolic and sp.count_ops(expr) <= 1500:
                residual = _normal(expr)
            return Decision(False, residual, value, "non-zero at a random rational point")
    if not symbolic:
        return Decision(None, expr, None, "zero at random rational points; no symbolic form")
    if sp.count_ops(expr) > max_ops:
        return Decision(None, expr, None, "zero at random rational points; too large to expand")
    r = _normal(expr)
    if r == 0:
        return Decision(True, sp.Integer(0))
    return Decision(False, r, None, "symbolic normal form is non-zero")


def _normal(expr: sp.Expr) -> sp.Expr:
    """Exact normal form: expand (enough when terms cancel as they stand); rational functions that
    need cancellation via :func:`rational_normal`."""
    r = sp.expand(expr)
    if r != 0 and _has_symbolic_denominator(r):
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


def inverse(M: sp.MatrixBase) -> tuple[sp.ImmutableMatrix, sp.Expr]:
    """Fraction-free inverse: returns (A, d) with M^-1 = A / d, A and d without common denominators
    beyond those of M's entries (M = N / c with polynomial N, M^-1 = c adj(N) / det(N))."""
    if M.rows == 1:
        num, den = sp.fraction(sp.cancel(M[0, 0]))
        return sp.ImmutableMatrix([[den]]), num
    dens = [sp.fraction(sp.cancel(e))[1] for e in M]
    c = sp.lcm_list(dens) if dens else sp.Integer(1)
    N = (M * c).applyfunc(sp.cancel)
    det = sp.factor(sp.expand(N.det(method="berkowitz")))
    adj = N.adjugate(method="berkowitz").applyfunc(sp.expand)
    return sp.ImmutableMatrix(adj * c), det
