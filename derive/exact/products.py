"""A polynomial kept as the sum of products it was built from, for cheap exact evaluation.

The Lyapunov residual is a sum p = sum_i k_i a_i b_i of products of much smaller polynomials (a
chain-rule derivative times a flow). Evaluation at a point is a ring homomorphism, so
p(v) = sum_i k_i a_i(v) b_i(v): evaluating the factors costs sum_i (len a_i + len b_i) term
evaluations instead of len p (725 000 terms for a 5-link arm's Theorem 1 part, whose factors
hold a few thousand). The terms of p free of a set of generators (:meth:`Products.restricted`)
are p with those generators set to 0; the terms holding them are p minus that.

Values are exact (:class:`fractions.Fraction`) or modulo a prime (None when a denominator
vanishes modulo that prime: the caller tries another prime or the exact value).
"""

from __future__ import annotations

from fractions import Fraction
from typing import cast

from .evaluation import modular_terms, residues
from .polynomial import BITS, Poly
from .ring import Ring, split_values

SMALL_TERMS = 2_000  # factors up to this size are evaluated modulo a prime in plain Python ints


class Products:
    """p = sum_i k_i a_i b_i over ``pairs`` [(k_i, a_i, b_i)]; with ``zero`` (a generator-set
    mask) the terms of that sum free of those generators (``present=False``) or holding one of
    them (``present=True``)."""

    def __init__(
        self, R: Ring, pairs: list[tuple[int, Poly, Poly]], zero: int = 0, present: bool = False
    ) -> None:
        self.R, self.pairs, self.zero, self.present = R, pairs, zero, present

    def restricted(self, mask: int, present: bool) -> Products:
        """The terms free of (``present=False``) or holding (``present=True``) a generator of
        ``mask`` (only on an unrestricted sum)."""
        if self.zero:
            raise ValueError("already restricted")
        return Products(self.R, self.pairs, mask, present)

    def _zeroed(self, vals: dict[int, Fraction]) -> dict[int, Fraction]:
        out = dict(vals)
        for k in range(self.zero.bit_length() // BITS + 1):
            if (self.zero >> (BITS * k)) & 1:
                out[k] = Fraction(0)
        return out

    def _covered(self, vals: dict[int, Fraction]) -> bool:
        R = self.R
        for _, a, b in self.pairs:
            if not R.used(a) <= vals.keys() or not R.used(b) <= vals.keys():
                return False
        return True

    def exact(self, vals: dict[int, Fraction]) -> Fraction | None:
        """The exact value at ``vals`` (None when a factor holds a generator without a value)."""
        if not self._covered(vals):
            return None
        # without a prime the sums are exact (Fraction) and never None
        whole = cast(Fraction, self._sum(vals, None))
        if not self.zero:
            return whole
        free = cast(Fraction, self._sum(self._zeroed(vals), None))
        return whole - free if self.present else free

    def mod(self, vals: dict[int, Fraction], prime: int) -> int | None:
        """The value modulo ``prime`` (None: a denominator vanishes mod prime, or a factor holds
        a generator without a value)."""
        if not self._covered(vals):
            return None
        # modulo a prime the sums are ints (None: a denominator vanishes)
        whole = cast("int | None", self._sum(vals, prime))
        if whole is None or not self.zero:
            return whole
        free = cast("int | None", self._sum(self._zeroed(vals), prime))
        if free is None:
            return None
        return (whole - free) % prime if self.present else free

    def _sum(self, vals: dict[int, Fraction], prime: int | None) -> Fraction | int | None:
        memo: dict[int, Fraction | int | None] = {}
        nums = split_values(vals) if prime is None else {}
        res = residues(vals, prime) if prime is not None else {}

        def value(p: Poly) -> Fraction | int | None:
            key = id(p)
            if key not in memo:
                if prime is None:
                    memo[key] = self.R.evaluate_split(p, nums)
                elif len(p) <= SMALL_TERMS:
                    memo[key] = modular_terms(self.R, p, res, prime)
                else:
                    memo[key] = self.R.evaluate_mod(p, vals, prime)  # columns cached per factor
            return memo[key]

        total: Fraction | int = 0 if prime is not None else Fraction(0)
        for k, a, b in self.pairs:
            va = value(a)
            if va is None:
                return None
            if not va:
                continue
            vb = value(b)
            if vb is None:
                return None
            total = total + k * va * vb
            if prime is not None:
                total %= prime
        return total
