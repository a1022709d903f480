"""The exact ring of the Lyapunov identities: generators, conversion from and to SymPy, clearing
of denominators and exact evaluation.

Its elements are :class:`derive.exact.polynomial.Poly` (packed monomials, integer coefficients over
one common denominator): the arithmetic costs far less than SymPy's ``PolyElement`` (tuples as long
as the number of generators, 500+ in Theorem 2).

Generators are SymPy objects: plain symbols; applied functions (sin x, cos x, placeholders W(q)
standing for M^-1(q), Derivative(W, q_k)) as independent generators; and for each denominator
base b (any polynomial expression under a negative integer power) a generator standing for 1/b.
The identity p == 0 (as a function, b != 0) holds iff the cleared polynomial b^K p with
b (1/b) = 1 substituted is zero (:meth:`Ring.clear`). With function generators (sin, cos, W)
independent, zero proves the identity; non-zero does not disprove it (sin^2 + cos^2 = 1,
W = M^-1), which callers decide at exact points.

Every multiplication adds len(a) len(b) to a deterministic work counter; past ``max_work`` it
raises :class:`BudgetExceeded`, so a proof is bounded and reproducible (no wall clock).
"""

from __future__ import annotations

from collections.abc import Iterable
from fractions import Fraction

import sympy as sp

from . import evaluation
from .evaluation import split_values
from .polynomial import BITS, BudgetExceeded, Coeff, ExponentOverflow, Poly, exponents
from .polynomial import FIELD as _FIELD

__all__ = ["BITS", "BudgetExceeded", "Coeff", "DEFAULT_MAX_WORK", "ExponentOverflow", "Poly",
           "Ring", "split_values"]

DEFAULT_MAX_WORK = 400_000_000  # term products per ring (one theorem pair); see BudgetExceeded


class Ring:
    """Generators (SymPy objects) and conversion from and to SymPy; see the module docstring.

    Generators are added as conversion meets them. ``max_work`` bounds the term products of all
    multiplications in this ring (:class:`BudgetExceeded`).
    """

    def __init__(self, max_work: int = DEFAULT_MAX_WORK) -> None:
        self.gens: list[sp.Expr] = []  # generator k's SymPy object (1/b for an inverse)
        self.index: dict[sp.Expr, int] = {}
        self.bases: dict[int, sp.Expr] = {}  # inverse generator -> its base b
        self.inverse_of: dict[sp.Expr, int] = {}  # base b -> its inverse generator
        self.base_poly: dict[int, Poly] = {}
        self.high = 0
        self.work = 0
        self.max_work = max_work
        self._memo: dict[sp.Expr, Poly] = {}
        self.defined: dict[sp.Symbol, sp.Expr] = {}  # see define

    # -- bookkeeping -------------------------------------------------------------------------
    def charge(self, work: int) -> None:
        """Add ``work`` term products; raise BudgetExceeded past ``max_work``."""
        self.work += work
        if self.work > self.max_work:
            raise BudgetExceeded(self.work, self.max_work)

    def spread(self, mask: int) -> int:
        """A generator-set mask (field value 1 per generator) widened to whole fields."""
        return mask * _FIELD

    def zero(self) -> Poly:
        return Poly(self, {})

    def one(self) -> Poly:
        return Poly(self, {0: 1})

    def const(self, c: Coeff) -> Poly:
        c = Fraction(c)
        return Poly(self, {0: c.numerator}, c.denominator) if c else self.zero()

    def gen_index(self, x: sp.Expr) -> int:
        """Index of generator x (added when new)."""
        k = self.index.get(x)
        if k is None:
            k = len(self.gens)
            self.gens.append(x)
            self.index[x] = k
            self.high |= 1 << (BITS * k + BITS - 1)
        return k

    def gen(self, x: sp.Expr) -> Poly:
        return Poly(self, {1 << (BITS * self.gen_index(x)): 1})

    def mask(self, xs: Iterable[sp.Expr]) -> int:
        """Generator-set mask of the generators among ``xs`` (others ignored)."""
        out = 0
        for x in xs:
            k = self.index.get(x)
            if k is not None:
                out |= 1 << (BITS * k)
        return out

    def exponents(self, m: int) -> list[tuple[int, int]]:
        """(generator, exponent) pairs of monomial m."""
        return exponents(m)

    # -- conversion --------------------------------------------------------------------------
    def define(self, symbol: sp.Symbol, value: sp.Expr) -> None:
        """Convert ``symbol`` as ``value`` from now on (never a generator): a large expression
        can enter SymPy products as one symbol and be expanded only here, exactly."""
        if symbol in self.index:
            raise ValueError(f"{symbol} is already a generator")
        self.defined[symbol] = value

    def inverse_gen(self, base: sp.Expr) -> int:
        """The generator standing for 1/base (base != 0 by assumption)."""
        k = self.inverse_of.get(base)
        if k is None:
            b = self.conv(base)
            k = self.gen_index(1 / base)
            self.inverse_of[base] = k
            self.bases[k] = base
            self.base_poly[k] = b
        return k

    def conv(self, x: sp.Expr) -> Poly:
        """SymPy expression -> polynomial (new generators added)."""
        x = sp.sympify(x)
        hit = self._memo.get(x)
        if hit is not None:
            return hit
        if x.is_Rational:
            out = Poly(self, {0: int(x.p)}, int(x.q)) if x else self.zero()
        elif x.is_Symbol and x in self.defined:
            out = self.conv(self.defined[x])
        elif x.is_Symbol or isinstance(x, sp.Function | sp.Derivative):
            out = self.gen(x)
        elif x.is_Add:
            out = self.zero()
            for a in x.args:
                out = out + self.conv(a)
        elif x.is_Mul:
            out = self.one()
            for a in x.args:
                out = out * self.conv(a)
        elif x.is_Pow and x.exp.is_Integer:
            k = int(x.exp)
            if k >= 0:
                out = self.conv(x.base) ** k
            elif x.base.is_Rational:
                v = x.base**k
                out = Poly(self, {0: int(v.p)}, int(v.q))
            else:
                out = Poly(self, {(-k) << (BITS * self.inverse_gen(x.base)): 1})
        else:
            raise TypeError(f"cannot convert {type(x).__name__} {x} to a polynomial")
        self._memo[x] = out
        return out

    def expr(self, p: Poly) -> sp.Expr:
        """The SymPy expression of p (inverse generators as 1/b)."""
        terms = []
        for m, c in p.t.items():
            c = sp.Rational(c, p.d) if p.d != 1 else c
            f = [self.gens[g] ** e for g, e in self.exponents(m)]
            terms.append(sp.Mul(sp.sympify(c), *f))
        return sp.Add(*terms)

    # -- decisions ---------------------------------------------------------------------------
    def clear(self, p: Poly) -> tuple[Poly, sp.Expr]:
        """(c, D) with p = c / D as functions: c free of the inverse generators, D the product of
        the bases' powers (non-zero); see :meth:`clear_powers`."""
        c, powers = self.clear_powers(p)
        D = sp.Integer(1)
        for k, degree in powers:
            D *= self.bases[k] ** degree
        return c, D

    def clear_powers(
        self, p: Poly, target: dict[int, int] | None = None
    ) -> tuple[Poly, list[tuple[int, int]]]:
        """(c, [(inverse generator k, degree K_k)]) with p = c / prod_k b_k^K_k. K_k is p's
        degree in 1/b_k, or ``target[k]`` when given (for a common denominator of several
        polynomials; it must be at least that degree). Bases that are a generator with
        coefficient 1 (gamma, lambda_k, ...) are cleared by shifting exponents, the others by
        multiplication."""

        def degree_of(k: int) -> int:
            d = p.degree(k)
            if target is None:
                return d
            if target.get(k, 0) < d:
                raise ValueError(f"target degree {target.get(k, 0)} below {d} for {self.gens[k]}")
            return target.get(k, 0)

        powers: list[tuple[int, int]] = []
        monomial = [k for k in sorted(self.bases) if self._is_monomial(k)]
        if p and monomial:
            # one pass: b^K (1/b)^e -> b^(K - e) for every generator base b at once
            degrees = [(k, degree_of(k)) for k in monomial]
            degrees = [(k, d) for k, d in degrees if d]
            moves = [(BITS * k, next(iter(self.base_poly[k].t)), d) for k, d in degrees]
            t: dict[int, int] = {}
            for m, c in p.t.items():
                for s, mb, d in moves:
                    e = (m >> s) & _FIELD
                    m += mb * (d - e) - (e << s)
                v = t.get(m, 0) + c
                if v:
                    t[m] = v
                else:
                    t.pop(m, None)
            for m in t:
                if m & self.high:
                    raise ExponentOverflow("an exponent exceeds the packed field")
            p = Poly(self, t, p.d if t else 1)
            powers += degrees
        for k in sorted(set(self.bases) - set(monomial)):
            if not p:
                break
            degree = degree_of(k)
            if degree == 0:
                continue
            s = BITS * k
            groups: dict[int, dict[int, int]] = {}
            for m, c in p.t.items():
                e = (m >> s) & _FIELD
                groups.setdefault(e, {})[m - (e << s)] = c
            b = self.base_poly[k]
            out = self.zero()
            pw = {0: self.one()}
            for e in range(1, degree + 1):
                pw[e] = pw[e - 1] * b
            for e, g in groups.items():
                out.accumulate(Poly(self, g, p.d) * pw[degree - e])
            p = out
            powers.append((k, degree))
        return p, powers

    def _is_monomial(self, k: int) -> bool:
        b = self.base_poly[k]
        return len(b) == 1 and b.d == 1 and next(iter(b.t.values())) == 1

    def is_zero(self, p: Poly) -> bool:
        """p == 0 as a function of independent generators (bases non-zero)."""
        return not self.clear(p)[0]

    def evaluate(self, p: Poly, values: dict[int, Fraction]) -> Fraction:
        """p at exact values of its generators (generator index -> value);
        :func:`derive.exact.evaluation.exact`."""
        return evaluation.exact(self, p, split_values(values))

    def evaluate_split(self, p: Poly, nums: dict[int, tuple[int, int]]) -> Fraction:
        """:meth:`evaluate` with the values as (numerator, denominator) pairs
        (:func:`split_values`, once for many polynomials)."""
        return evaluation.exact(self, p, nums)

    def evaluate_mod(self, p: Poly, values: dict[int, Fraction], prime: int) -> int | None:
        """p at ``values`` modulo ``prime``; :func:`derive.exact.evaluation.modular`."""
        return evaluation.modular(p, values, prime)

    def used(self, p: Poly) -> set[int]:
        """Generators occurring in p."""
        acc = 0
        for m in p.t:
            acc |= m
        return {g for g, _ in self.exponents(acc)} if acc else set()
