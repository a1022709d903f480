"""Decisions of one residual part of a Lyapunov computation: proofs, exact witnesses at random
points, or ``undecided`` with the reason (:class:`Sampling`, mixed into
:class:`derive.proofs.certificate.Loop`).

- zero in the ring (denominators cleared; sin, cos, W independent): holds, proved;
- no function generators left: a non-zero polynomial, fails; exact value at a random point;
- otherwise exact values at random rational points (sin/cos on the unit circle, W = M^-1 and
  dW/dq_k = -W dM/dq_k W there): non-zero fails with that witness; zero at every point is
  undecided (an identity only modulo W M = I or sin^2 + cos^2 = 1).

Large parts are evaluated through the products they were built from
(:class:`derive.exact.products.Products`) and screened modulo PRIMES before any exact evaluation.
"""

from __future__ import annotations

import random
from fractions import Fraction
from typing import Any

import symengine as se
import sympy as sp

from ..exact.algebra import Decision, Point, decide_zero, from_symengine, to_symengine
from ..exact.ring import Poly, Ring

MAX_RESIDUAL_TERMS = 400  # failing parts with more terms keep no expression (witness and why)
MAX_SYMPY_TERMS = 2_000  # a part with sin/cos left is handed to decide_zero only up to this size
POINTS = 3  # random exact points tried for a witness
CLEAR_TERMS = 20_000  # a failing part up to this size is cleared for its exact normal form
EXACT_TERMS = 2_000  # larger parts are screened modulo PRIMES at a point before exact evaluation
PRIMES = (2147483629, 2147483587)


class Sampling:
    """The decision methods of :class:`derive.proofs.certificate.Loop` (they read its ``ring``,
    ``placeholders``, ``estimates``, ``_plans`` and ``_powers``)."""

    ring: Ring
    placeholders: list[tuple[Any, Any]]
    estimates: Any
    _plans: dict[int, Any]
    _powers: Any

    def _nonzero(self, p: Poly, vals: dict[int, Fraction]) -> bool:
        """:func:`_nonzero_at`, through p's products when it has them (a large p)."""
        plan = self._plans.get(id(p))
        if plan is None or len(p) <= EXACT_TERMS:
            return _nonzero_at(self.ring, p, vals)
        for prime in PRIMES:
            v = plan.mod(vals, prime)
            if v is not None:
                return v != 0
        exact = plan.exact(vals)
        return _nonzero_at(self.ring, p, vals) if exact is None else exact != 0

    def _exact(self, p: Poly, vals: dict[int, Fraction]) -> Fraction:
        """The exact value of p at ``vals``, through its products when it has them."""
        plan = self._plans.get(id(p))
        if plan is not None and len(p) > EXACT_TERMS:
            v = plan.exact(vals)
            if v is not None:
                return v
        return self.ring.evaluate(p, vals)

    def decide(self, p: Poly) -> Decision:
        """Decide p == 0 (see the module docstring)."""
        R = self.ring
        if not p:
            return Decision(True, sp.Integer(0))
        trig = any(isinstance(x, sp.sin | sp.cos) for x in R.gens)
        small = len(p) <= MAX_SYMPY_TERMS
        functions = any(not x.is_Symbol and k not in R.bases for k, x in enumerate(R.gens))
        if functions and self._independent_value(p):
            # not zero even with sin, cos, W independent: no clearing needed to sample it
            self._powers = []
            if trig and not self.placeholders and small:
                return decide_zero(R.expr(p))  # reduced modulo sin^2 + cos^2 = 1 there
            return self._sampled(p, p, sp.Integer(1))
        if not functions:
            return self._polynomial(p)
        cleared, powers = R.clear_powers(p)
        self._powers = powers
        D = sp.Mul(*[R.bases[k] ** d for k, d in powers])
        if not cleared:
            return Decision(True, sp.Integer(0))
        if trig and not self.placeholders and len(cleared) <= MAX_SYMPY_TERMS:
            return decide_zero(R.expr(p))
        return self._sampled(p, cleared, D)

    def _independent_value(self, p: Poly) -> bool:
        """p at one random point where every generator (sin, cos, W, dW included) is an
        independent rational and each 1/b is the inverse of b there (0 also when a base
        vanishes): non-zero proves p is not the zero polynomial."""
        R = self.ring
        rng = random.Random(17)
        vals = {
            k: Fraction(rng.randint(-97, 97), rng.randint(1, 89))
            for k, x in enumerate(R.gens)
            if k not in R.bases
        }
        return self._inverses(p, vals) and self._nonzero(p, vals)

    def _involved(self, cleared: Poly) -> str:
        R = self.ring
        names = sorted({str(R.gens[g]) for g in R.used(cleared)} & {str(x) for x in self.estimates})
        return ", ".join(names[:12]) + (", ..." if len(names) > 12 else "")

    def _kept(self, cleared: Poly, D: sp.Expr, value, why: str) -> Decision:
        if len(cleared) <= MAX_RESIDUAL_TERMS:
            return Decision(False, self.ring.expr(cleared) / D, value, why)
        why += f" ({len(cleared)} terms, in the estimates {self._involved(cleared)}; "
        why += "expression not kept)"
        return Decision(False, None, value, why)

    def _witness(self, p: Poly) -> sp.Rational | None:
        """p (no function generators) at up to POINTS random rational points (positive values
        for positive symbols, drawn in sorted symbol order, 1/b exact): the first non-zero
        value, or None."""
        R = self.ring
        rng = random.Random(1)
        plain = sorted((x for x in R.gens if x.is_Symbol), key=sp.default_sort_key)
        for _ in range(POINTS):
            vals = {}
            for x in plain:
                num = rng.randint(1, 20) if x.is_positive else rng.randint(-20, 20)
                vals[R.index[x]] = Fraction(num, 7 if x.is_positive else 11)
            if not self._inverses(p, vals) or not self._nonzero(p, vals):
                continue
            value = self._exact(p, vals)
            if value:
                return _rational(value)
        return None

    def _polynomial(self, p: Poly) -> Decision:
        """p free of function generators: an exact non-zero value proves failure; the cleared
        polynomial proves zero (and is the residual's normal form when p is small)."""
        R = self.ring
        value = self._witness(p)
        if value is not None and len(p) > CLEAR_TERMS:
            why = "non-zero at a random rational point"
            why += f" ({len(p)} terms before clearing denominators, in the estimates "
            why += f"{self._involved(p)}; expression not kept)"
            return Decision(False, None, value, why)
        cleared, D = R.clear(p)
        if not cleared:
            return Decision(True, sp.Integer(0))
        why = "non-zero at a random rational point" if value else "non-zero polynomial"
        return self._kept(cleared, D, value, why)

    def _inverses(self, p: Poly, vals: dict[int, Fraction]) -> bool:
        """Values of the inverse generators 1/b from ``vals`` (False when a base vanishes)."""
        R = self.ring
        for k, b in sorted(R.base_poly.items()):
            v = R.evaluate(b, vals)
            if v == 0:
                return False
            vals[k] = 1 / v
        return True

    def _sampled(self, p: Poly, cleared: Poly, D: sp.Expr) -> Decision:
        """Exact values at random points with W = M^-1 and trig on the unit circle."""
        rng = random.Random(1)
        for _ in range(POINTS):
            value = self._value_at_point(cleared, rng)
            if value is None:
                continue
            if value != 0:
                return self._kept(cleared, D, value, "non-zero at a random rational point")
        why = (
            f"zero at {POINTS} random rational points (W = M^-1 there; exact arithmetic, parts "
            f"over {EXACT_TERMS} terms modulo a 31-bit prime) but not an identity in "
            "independent W, sin, cos: undecided (an identity only modulo W M = I, "
            "sin^2 + cos^2 = 1)"
        )
        return Decision(None, None, None, why)

    def _value_at_point(self, p: Poly, rng: random.Random) -> sp.Expr | None:
        R = self.ring
        symbols = {x for x in R.gens if x.is_Symbol}
        trig = [x for x in R.gens if isinstance(x, sp.sin | sp.cos)]
        angles: set[sp.Symbol] = set()
        for f in trig:
            angles |= f.free_symbols
        for a, _ in self.placeholders:
            symbols |= a.M.free_symbols
            for f in a.M.atoms(sp.sin, sp.cos):
                angles |= f.free_symbols
        point = Point(symbols, angles, rng)
        vals: dict[int, Fraction] = {}
        kept: set[int] = set()  # angles that also appear as plain symbols: stay symbolic
        for k, x in enumerate(R.gens):
            if x.is_Symbol:
                if x in point.values:
                    vals[k] = Fraction(int(point.values[x].p), int(point.values[x].q))
                else:
                    kept.add(k)
            elif isinstance(x, sp.sin | sp.cos):
                v = point._trig(x)
                vals[k] = Fraction(int(v.p), int(v.q))
        for a, W in self.placeholders:
            Mv = sp.Matrix(point.evaluate(a.M))
            if Mv.det() == 0:
                return None
            Wv = Mv.inv()
            dW = {qk: -Wv * sp.Matrix(point.evaluate(_diff(a.M, qk))) * Wv for qk in a.q}
            for r in range(a.n):
                for c in range(r, a.n):
                    for target, v in [(W[r, c], Wv[r, c])] + [
                        (sp.Derivative(W[r, c], qk), dW[qk][r, c]) for qk in a.q
                    ]:
                        if target in R.index:
                            vals[R.index[target]] = Fraction(int(v.p), int(v.q))
        for k, b in sorted(R.base_poly.items()):
            if R.used(b) & kept:
                return None
            v = R.evaluate(b, vals)
            if v == 0:
                return None
            vals[k] = 1 / v
        missing = [R.gens[k] for k in R.used(p) if k not in vals and k not in kept]
        if missing:
            raise ValueError(f"no exact value for {missing[0]}")
        scale = Fraction(1)
        for k, d in self._powers:
            scale *= vals[k] ** d
        if not kept:
            if not self._nonzero(p, vals):
                return sp.Integer(0)
            return _rational(self._exact(p, vals) * scale)
        # a polynomial in the angles kept symbolic: non-zero proves non-zero at angle + 2 pi k.
        # A large one is first screened with the kept angles at random values (non-zero there
        # proves the polynomial in them non-zero; zero proves nothing and counts as zero).
        if len(p) > EXACT_TERMS:
            screen = dict(vals)
            other = random.Random(23)
            for k in kept:
                screen[k] = Fraction(other.randint(-97, 97), other.randint(1, 89))
            if not self._nonzero(p, screen):
                return sp.Integer(0)
        rest: dict[int, Fraction] = {}
        for m, c in p.t.items():
            key, v = 0, Fraction(c, p.d)
            for g, e in R.exponents(m):
                if g in kept:
                    key += e << (8 * g)
                else:
                    v *= vals[g] ** e
            rest[key] = rest.get(key, 0) + v
        return R.expr(Poly.of(R, {m: c * scale for m, c in rest.items() if c}))


_DIFFS: dict[tuple[sp.ImmutableMatrix, sp.Symbol], sp.ImmutableMatrix] = {}


def _diff(M: sp.ImmutableMatrix, q: sp.Symbol) -> sp.ImmutableMatrix:
    """dM/dq, differentiated in SymEngine (cached: every point of every part of every theorem
    needs it; only its exact values at points are used)."""
    key = (M, q)
    if key not in _DIFFS:
        symbols = M.free_symbols
        v = se.Symbol(q.name)
        entries = [from_symengine(se.diff(to_symengine(e), v), symbols) for e in M]
        _DIFFS[key] = sp.ImmutableMatrix(M.rows, M.cols, entries)
    return _DIFFS[key]


def _nonzero_at(R: Ring, p: Poly, vals: dict[int, Fraction]) -> bool:
    """Whether p is non-zero at ``vals``: exactly for small p; for large p modulo the first of
    PRIMES that keeps every denominator (a non-zero residue proves it; a zero residue is taken
    as zero, which never proves anything: the caller then clears or says undecided)."""
    if len(p) <= EXACT_TERMS:
        return R.evaluate(p, vals) != 0
    for prime in PRIMES:
        v = R.evaluate_mod(p, vals, prime)
        if v is not None:
            return v != 0
    return R.evaluate(p, vals) != 0


def _rational(v: Fraction) -> sp.Rational:
    return sp.Rational(v.numerator, v.denominator)
