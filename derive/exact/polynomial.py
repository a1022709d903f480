"""A sparse polynomial over QQ with packed monomials and integer coefficients over one
denominator: the element type of :class:`derive.exact.ring.Ring`.

A polynomial is ``t / d``: ``t`` maps packed monomials to non-zero Python ints, ``d >= 1`` is one
common denominator (so arithmetic runs on ints, never on :class:`fractions.Fraction`; the
common factor ``gcd(t, d)`` is removed after each product; sums keep the lcm of their
denominators). A monomial is one Python int holding the
exponent of generator k in bits [BITS k, BITS (k + 1)): multiplying monomials is adding ints.
An exponent reaching ``2**(BITS - 1)`` raises :class:`ExponentOverflow` (never a silent carry).

Every multiplication adds len(a) len(b) to its ring's deterministic work counter; past the
ring's ``max_work`` it raises :class:`BudgetExceeded` (no wall clock).
"""

from __future__ import annotations

import math
import re
from fractions import Fraction
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .ring import Ring

BITS = 8
FIELD = (1 << BITS) - 1

Coeff = int | Fraction


class BudgetExceeded(Exception):
    """A computation needed more term products than its ring's budget allows."""

    def __init__(self, work: int, budget: int) -> None:
        super().__init__(f"more than {budget} term products (at {work})")
        self.work, self.budget = work, budget


class ExponentOverflow(Exception):
    """An exponent does not fit its packed field."""


_NONZERO = re.compile(rb"[^\x00]")


def exponents(m: int) -> list[tuple[int, int]]:
    """(generator, exponent) pairs of packed monomial m."""
    if not m:
        return []
    raw = m.to_bytes((m.bit_length() + 7) // 8, "little")
    return [(i.start(), raw[i.start()]) for i in _NONZERO.finditer(raw)]


def _reduced(t: dict[int, int], d: int) -> tuple[dict[int, int], int]:
    """(t / g, d / g) with g = gcd of d and every coefficient (d stays positive)."""
    if d == 1 or not t:
        return t, (1 if not t else d)
    g = math.gcd(d, *t.values())
    if g == 1:
        return t, d
    return {m: c // g for m, c in t.items()}, d // g


class Poly:
    """A polynomial ``t / d`` of a :class:`~derive.exact.ring.Ring` (immutable by convention, except
    :meth:`accumulate` on a polynomial its caller owns).

    Attributes:
        R: the ring (generators, work counter).
        t: packed monomial -> non-zero integer numerator.
        d: the common denominator (int >= 1).
    """

    __slots__ = ("R", "t", "d", "_columns", "_decoded")

    def __init__(self, R: Ring, t: dict[int, int], d: int = 1) -> None:
        self.R, self.t, self.d = R, t, d
        self._columns: tuple | None = None
        self._decoded: list[tuple[int, list[tuple[int, int]]]] | None = None

    def decoded(self) -> list[tuple[int, list[tuple[int, int]]]]:
        """(numerator, [(generator, exponent), ...]) per term (cached: evaluated many times)."""
        if self._decoded is None:
            self._decoded = [(c, exponents(m)) for m, c in self.t.items()]
        return self._decoded

    @classmethod
    def of(cls, R: Ring, coeffs: dict[int, Coeff]) -> Poly:
        """The polynomial with exact (int or Fraction) coefficients ``coeffs`` (zeros dropped)."""
        d = 1
        for c in coeffs.values():
            if isinstance(c, Fraction) and c.denominator != 1:
                d = d * c.denominator // math.gcd(d, c.denominator)
        t = {m: int(c * d) for m, c in coeffs.items() if c}
        return cls(R, *_reduced(t, d))

    def coeff(self, m: int) -> Coeff:
        """The exact coefficient of monomial m (0 when absent)."""
        c = self.t.get(m, 0)
        return c if self.d == 1 else Fraction(c, self.d)

    def items(self) -> list[tuple[int, Coeff]]:
        """(monomial, exact coefficient) pairs."""
        if self.d == 1:
            return list(self.t.items())
        return [(m, Fraction(c, self.d)) for m, c in self.t.items()]

    def columns(self) -> tuple[list, list[int]]:
        """(columns, numerators): per generator present (g, term rows, exponents there) of the
        terms x generators exponent matrix, and the integer numerators in the same term order
        (cached; the common denominator is ``d``)."""
        if self._columns is None:
            keys = list(self.t)
            width = max((max(m.bit_length() for m in keys) + 7) // 8, 1) if keys else 1
            raw = b"".join(m.to_bytes(width, "little") for m in keys)
            E = np.frombuffer(raw, dtype=np.uint8).reshape(len(keys), width)
            rows, gens = np.nonzero(E)  # one contiguous pass, row-major
            order = np.argsort(gens, kind="stable")  # grouped by generator, rows ascending
            rows, gens = rows[order], gens[order]
            exps = E[rows, gens]
            starts = np.flatnonzero(np.diff(gens)) + 1
            cols = [
                (int(gens[a]), rows[a:b], exps[a:b])
                for a, b in zip(np.r_[0, starts], np.r_[starts, len(gens)], strict=True)
                if b > a
            ]
            self._columns = (cols, [self.t[m] for m in keys])
        return self._columns

    def __len__(self) -> int:
        return len(self.t)

    def __bool__(self) -> bool:
        return bool(self.t)

    def __add__(self, o: Poly) -> Poly:
        if len(o.t) > len(self.t):
            self, o = o, self
        out = Poly(self.R, dict(self.t), self.d)
        out.accumulate(o)
        return out

    def accumulate(self, o: Poly) -> None:
        """self += o in place (only for a polynomial the caller owns, e.g. a fresh sum)."""
        if not o.t:
            return
        self._columns = self._decoded = None
        t = self.t
        if not t:
            self.t, self.d = dict(o.t), o.d
            return
        ko = 1
        if o.d != self.d:
            L = self.d * o.d // math.gcd(self.d, o.d)
            ks, ko = L // self.d, L // o.d
            if ks != 1:
                for m in t:
                    t[m] *= ks
            self.d = L
        for m, c in o.t.items():
            v = t.get(m, 0) + c * ko
            if v:
                t[m] = v
            else:
                t.pop(m, None)
        if not t:
            self.d = 1

    def __neg__(self) -> Poly:
        return Poly(self.R, {m: -c for m, c in self.t.items()}, self.d)

    def __sub__(self, o: Poly) -> Poly:
        return self + (-o)

    def scale(self, k: Coeff) -> Poly:
        """k p for a number k."""
        if not k:
            return self.R.zero()
        k = Fraction(k)
        t = {m: c * k.numerator for m, c in self.t.items()}
        return Poly(self.R, *_reduced(t, self.d * k.denominator))

    def __mul__(self, o: Poly) -> Poly:
        R = self.R
        a, b = self.t, o.t
        if not a or not b:
            return R.zero()
        R.charge(len(a) * len(b))
        if len(a) < len(b):
            a, b = b, a
        out: dict[int, int] = {}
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
        return Poly(R, *_reduced(t, self.d * o.d))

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
        return max(((m >> s) & FIELD for m in self.t), default=0)

    def diff(self, g: int) -> Poly:
        """Partial derivative by generator g (the other generators held fixed)."""
        s = BITS * g
        one = 1 << s
        t = {}
        for m, c in self.t.items():
            e = (m >> s) & FIELD
            if e:
                t[m - one] = c * e
        return Poly(self.R, t, self.d if t else 1)

    def select(self, mask: int, present: bool = True) -> Poly:
        """The terms whose monomial holds (``present``) or lacks every generator of ``mask``
        (a packed monomial with field 1 for each generator of the set)."""
        wide = self.R.spread(mask)
        if present:
            t = {m: c for m, c in self.t.items() if m & wide}
        else:
            t = {m: c for m, c in self.t.items() if not m & wide}
        return Poly(self.R, t, self.d if t else 1)
