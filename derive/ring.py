"""Exact sparse polynomials over QQ with packed monomials, for the Lyapunov identities.

A polynomial is a dict monomial -> coefficient (Python int or :class:`fractions.Fraction`). A
monomial is one Python int holding the exponent of generator k in bits [BITS k, BITS (k + 1)):
multiplying monomials is adding ints, so the arithmetic costs far less than SymPy's
``PolyElement`` (tuples as long as the number of generators, 500+ in Theorem 2). An exponent
reaching ``2**(BITS - 1)`` raises :class:`ExponentOverflow` (never a silent carry).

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

import re
from collections.abc import Iterable
from fractions import Fraction

import numpy as np
import sympy as sp

BITS = 8
_FIELD = (1 << BITS) - 1
_NONZERO = re.compile(rb"[^\x00]")
DEFAULT_MAX_WORK = 400_000_000  # term products per ring (one theorem pair); see BudgetExceeded


class BudgetExceeded(Exception):
    """A computation needed more term products than its ring's budget allows."""

    def __init__(self, work: int, budget: int) -> None:
        super().__init__(f"more than {budget} term products (at {work})")
        self.work, self.budget = work, budget


class ExponentOverflow(Exception):
    """An exponent does not fit its packed field."""


Coeff = int | Fraction


def _coeff(x: sp.Rational) -> Coeff:
    return int(x.p) if x.q == 1 else Fraction(int(x.p), int(x.q))


class Poly:
    """A polynomial of a :class:`Ring` (immutable by convention): ``t`` maps packed monomials to
    non-zero coefficients."""

    __slots__ = ("R", "t", "_columns")

    def __init__(self, R: Ring, t: dict[int, Coeff]) -> None:
        self.R, self.t = R, t
        self._columns: tuple | None = None

    def columns(self) -> tuple[list, list[int], list[int]]:
        """(columns, numerators, denominators): per generator present (g, term rows, exponents
        there) of the terms x generators exponent matrix, and the coefficients as exact integer
        pairs, in one term order (cached)."""
        if self._columns is None:
            keys = list(self.t)
            width = max((max(m.bit_length() for m in keys) + 7) // 8, 1) if keys else 1
            raw = b"".join(m.to_bytes(width, "little") for m in keys)
            E = np.frombuffer(raw, dtype=np.uint8).reshape(len(keys), width)
            coeffs = [self.t[m] for m in keys]
            cols = []
            for g in np.nonzero(E.any(axis=0))[0]:
                rows = np.nonzero(E[:, g])[0]
                cols.append((int(g), rows, E[rows, g]))
            self._columns = (
                cols,
                [int(c.numerator) for c in coeffs],
                [int(c.denominator) for c in coeffs],
            )
        return self._columns

    def __len__(self) -> int:
        return len(self.t)

    def __bool__(self) -> bool:
        return bool(self.t)

    def __add__(self, o: Poly) -> Poly:
        if len(o.t) > len(self.t):
            self, o = o, self
        out = Poly(self.R, dict(self.t))
        out.accumulate(o)
        return out

    def accumulate(self, o: Poly) -> None:
        """self += o in place (only for a polynomial the caller owns, e.g. a fresh sum)."""
        self._columns = None
        t = self.t
        for m, c in o.t.items():
            v = t.get(m, 0) + c
            if v:
                t[m] = v
            else:
                t.pop(m, None)

    def __neg__(self) -> Poly:
        return Poly(self.R, {m: -c for m, c in self.t.items()})

    def __sub__(self, o: Poly) -> Poly:
        return self + (-o)

    def scale(self, k: Coeff) -> Poly:
        """k p for a number k."""
        if not k:
            return self.R.zero()
        return Poly(self.R, {m: c * k for m, c in self.t.items()})

    def __mul__(self, o: Poly) -> Poly:
        R = self.R
        a, b = self.t, o.t
        if not a or not b:
            return R.zero()
        R.charge(len(a) * len(b))
        if len(a) < len(b):
            a, b = b, a
        out: dict[int, Coeff] = {}
        get = out.get
        for mb, cb in b.items():
            for ma, ca in a.items():
                k = ma + mb
                out[k] = get(k, 0) + ca * cb
        t = {m: c for m, c in out.items() if c}
        high = R.high
        for m in t:
            if m & high:
                raise ExponentOverflow("an exponent exceeds the packed field")
        return Poly(R, t)

    def __pow__(self, k: int) -> Poly:
        out = self.R.one()
        base = self
        while k:
            if k & 1:
                out = out * base
            k >>= 1
            if k:
                base = base * base
        return out

    def degree(self, g: int) -> int:
        """Degree in generator g."""
        s = BITS * g
        return max(((m >> s) & _FIELD for m in self.t), default=0)

    def diff(self, g: int) -> Poly:
        """Partial derivative by generator g (the other generators held fixed)."""
        s = BITS * g
        one = 1 << s
        t = {}
        for m, c in self.t.items():
            e = (m >> s) & _FIELD
            if e:
                t[m - one] = c * e
        return Poly(self.R, t)

    def select(self, mask: int, present: bool = True) -> Poly:
        """The terms whose monomial holds (``present``) or lacks every generator of ``mask``
        (a packed monomial with field 1 for each generator of the set)."""
        if present:
            return Poly(self.R, {m: c for m, c in self.t.items() if m & self.R.spread(mask)})
        return Poly(self.R, {m: c for m, c in self.t.items() if not m & self.R.spread(mask)})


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
        return Poly(self, {0: c} if c else {})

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
        if not m:
            return []
        raw = m.to_bytes((m.bit_length() + 7) // 8, "little")
        if BITS == 8:
            return [(i.start(), raw[i.start()]) for i in _NONZERO.finditer(raw)]
        raise NotImplementedError

    # -- conversion --------------------------------------------------------------------------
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
            out = self.const(_coeff(x))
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
                out = self.const(_coeff(x.base**k))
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
            c = sp.Rational(c.numerator, c.denominator) if isinstance(c, Fraction) else c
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

    def clear_powers(self, p: Poly) -> tuple[Poly, list[tuple[int, int]]]:
        """(c, [(inverse generator k, degree K_k)]) with p = c / prod_k b_k^K_k. Bases that are a
        generator with coefficient 1 (gamma, lambda_k, ...) are cleared by shifting exponents,
        the others by multiplication."""
        powers: list[tuple[int, int]] = []
        monomial = [k for k in sorted(self.bases) if self._is_monomial(k)]
        if p and monomial:
            # one pass: b^K (1/b)^e -> b^(K - e) for every generator base b at once
            degrees = [(k, p.degree(k)) for k in monomial]
            degrees = [(k, d) for k, d in degrees if d]
            moves = [(BITS * k, next(iter(self.base_poly[k].t)), d) for k, d in degrees]
            t: dict[int, Coeff] = {}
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
            p = Poly(self, t)
            powers += degrees
        for k in sorted(set(self.bases) - set(monomial)):
            if not p:
                break
            degree = p.degree(k)
            if degree == 0:
                continue
            s = BITS * k
            groups: dict[int, dict[int, Coeff]] = {}
            for m, c in p.t.items():
                e = (m >> s) & _FIELD
                groups.setdefault(e, {})[m - (e << s)] = c
            b = self.base_poly[k]
            out = self.zero()
            pw = {0: self.one()}
            for e in range(1, degree + 1):
                pw[e] = pw[e - 1] * b
            for e, g in groups.items():
                out.accumulate(Poly(self, g) * pw[degree - e])
            p = out
            powers.append((k, degree))
        return p, powers

    def _is_monomial(self, k: int) -> bool:
        b = self.base_poly[k]
        return len(b) == 1 and next(iter(b.t.values())) == 1

    def is_zero(self, p: Poly) -> bool:
        """p == 0 as a function of independent generators (bases non-zero)."""
        return not self.clear(p)[0]

    def evaluate(self, p: Poly, values: dict[int, Fraction]) -> Fraction:
        """p at exact values of its generators (generator index -> value). Integer arithmetic:
        terms are summed per denominator (few distinct ones), one Fraction per group."""
        nums: dict[int, tuple[int, int]] = {}
        for g, v in values.items():
            v = Fraction(v)
            nums[g] = (v.numerator, v.denominator)
        if len(p.t) > 2_000:
            return self._evaluate_columns(p, nums)
        groups: dict[int, Coeff] = {}
        cache: dict[tuple[int, int], tuple[int, int]] = {}
        for m, c in p.t.items():
            a, d = 1, 1
            for g, e in self.exponents(m):
                key = (g, e)
                f = cache.get(key)
                if f is None:
                    n0, d0 = nums[g]
                    f = cache[key] = (n0**e, d0**e)
                a *= f[0]
                d *= f[1]
            groups[d] = groups.get(d, 0) + c * a
        total = Fraction(0)
        for d, a in groups.items():
            total += Fraction(a) / d
        return total

    def _evaluate_columns(self, p: Poly, nums: dict[int, tuple[int, int]]) -> Fraction:
        """:meth:`evaluate` for large p: numerators and denominators multiplied column by column
        of the exponent matrix (exact Python ints in NumPy object arrays)."""
        cols, n_list, d_list = p.columns()
        num = np.array(n_list, dtype=object)
        den = np.array(d_list, dtype=object)
        for g, rows, exps in cols:
            n0, d0 = nums[g]
            top = int(exps.max())
            pn = np.array([n0**e for e in range(top + 1)], dtype=object)
            pd = np.array([d0**e for e in range(top + 1)], dtype=object)
            num[rows] = num[rows] * pn[exps]
            den[rows] = den[rows] * pd[exps]
        groups: dict[int, Coeff] = {}
        for a, d in zip(num.tolist(), den.tolist(), strict=True):
            groups[d] = groups.get(d, 0) + a
        total = Fraction(0)
        for d, a in groups.items():
            total += Fraction(a) / d
        return total

    def evaluate_mod(self, p: Poly, values: dict[int, Fraction], prime: int) -> int | None:
        """p at ``values`` modulo ``prime`` (< 2**31), vectorized; None when a denominator
        vanishes modulo prime. A non-zero result proves the exact value non-zero."""
        cols, n_list, d_list = p.columns()
        num = np.array([a % prime for a in n_list], dtype=np.int64)
        den = np.array([d % prime for d in d_list], dtype=np.int64)
        for g, rows, exps in cols:
            v = Fraction(values[g])
            n0, d0 = v.numerator % prime, v.denominator % prime
            if d0 == 0:
                return None
            top = int(exps.max())
            pn = np.array([pow(n0, e, prime) for e in range(top + 1)], dtype=np.int64)
            pd = np.array([pow(d0, e, prime) for e in range(top + 1)], dtype=np.int64)
            num[rows] = num[rows] * pn[exps] % prime
            den[rows] = den[rows] * pd[exps] % prime
        if np.any(den == 0):
            return None
        inv = np.ones_like(den)  # den^(prime - 2) by squaring: the inverses modulo prime
        base, k = den.copy(), prime - 2
        while k:
            if k & 1:
                inv = inv * base % prime
            base = base * base % prime
            k >>= 1
        return int((num * inv % prime).sum() % prime)

    def used(self, p: Poly) -> set[int]:
        """Generators occurring in p."""
        acc = 0
        for m in p.t:
            acc |= m
        return {g for g, _ in self.exponents(acc)} if acc else set()
