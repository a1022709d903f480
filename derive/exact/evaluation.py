"""Exact and modular values of ring polynomials (:class:`derive.exact.polynomial.Poly`) at points.

Exact values use integer arithmetic only: terms are summed per denominator (few distinct ones)
and divided once. Polynomials over 2 000 terms are evaluated column by column of their
exponent matrix (:meth:`~derive.exact.polynomial.Poly.columns`), exactly in NumPy object arrays or
modulo a prime in int64 arrays (a non-zero residue proves the exact value non-zero; a zero one
proves nothing).
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import TYPE_CHECKING

import numpy as np

from .polynomial import Poly

if TYPE_CHECKING:
    from .ring import Ring

COLUMN_TERMS = 2_000  # above this many terms exact values are computed column by column


def split_values(values: dict[int, Fraction]) -> dict[int, tuple[int, int]]:
    """Generator values as exact (numerator, denominator) integer pairs."""
    out = {}
    for g, v in values.items():
        v = Fraction(v)
        out[g] = (v.numerator, v.denominator)
    return out


def exact(R: Ring, p: Poly, nums: dict[int, tuple[int, int]]) -> Fraction:
    """p at the exact values ``nums`` (generator -> (numerator, denominator))."""
    if len(p.t) > COLUMN_TERMS:
        return _exact_columns(p, nums)
    groups: dict[int, int] = {}
    cache: dict[tuple[int, int], tuple[int, int]] = {}
    for c, exps in p.decoded():
        a, d = 1, 1
        for g, e in exps:
            key = (g, e)
            f = cache.get(key)
            if f is None:
                n0, d0 = nums[g]
                f = cache[key] = (n0**e, d0**e)
            a *= f[0]
            d *= f[1]
        groups[d] = groups.get(d, 0) + c * a
    return _total(groups, p.d)


def _exact_columns(p: Poly, nums: dict[int, tuple[int, int]]) -> Fraction:
    """:func:`exact` for large p: numerators and denominators multiplied column by column of
    the exponent matrix (exact Python ints in NumPy object arrays)."""
    cols, n_list = p.columns()
    num = np.array(n_list, dtype=object)
    den = np.ones(len(n_list), dtype=object)
    for g, rows, exps in cols:
        n0, d0 = nums[g]
        top = int(exps.max())
        pn = np.array([n0**e for e in range(top + 1)], dtype=object)
        pd = np.array([d0**e for e in range(top + 1)], dtype=object)
        num[rows] = num[rows] * pn[exps]
        den[rows] = den[rows] * pd[exps]
    groups: dict[int, int] = {}
    for a, d in zip(num.tolist(), den.tolist(), strict=True):
        groups[d] = groups.get(d, 0) + a
    return _total(groups, p.d)


def modular(p: Poly, values: dict[int, Fraction], prime: int) -> int | None:
    """p at ``values`` modulo ``prime`` (< 2**31), vectorized; None when a denominator vanishes
    modulo prime. A non-zero result proves the exact value non-zero."""
    if p.d % prime == 0:
        return None
    cols, n_list = p.columns()
    num = np.array([a % prime for a in n_list], dtype=np.int64)
    den = np.full(len(n_list), p.d % prime, dtype=np.int64)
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


def residues(values: dict[int, Fraction], prime: int) -> dict[int, int | None]:
    """Generator values modulo ``prime`` (None where the denominator vanishes modulo prime)."""
    out: dict[int, int | None] = {}
    for g, v in values.items():
        v = Fraction(v)
        d = v.denominator % prime
        out[g] = None if d == 0 else v.numerator * pow(d, prime - 2, prime) % prime
    return out


def modular_terms(R: Ring, p: Poly, res: dict[int, int | None], prime: int) -> int | None:
    """:func:`modular` term by term in Python ints from :func:`residues` (no NumPy set-up:
    the fast path for small polynomials evaluated many times)."""
    if p.d % prime == 0:
        return None
    total = 0
    cache: dict[tuple[int, int], int] = {}
    for c, exps in p.decoded():
        a = c
        for g, e in exps:
            key = (g, e)
            f = cache.get(key)
            if f is None:
                v = res[g]
                if v is None:
                    return None
                f = cache[key] = pow(v, e, prime)
            a = a * f % prime
        total += a
    return total * pow(p.d, prime - 2, prime) % prime


def _total(groups: dict[int, int], d: int) -> Fraction:
    """sum_k a_k / k over ``groups`` {k: a_k}, divided by d: one common denominator, one
    Fraction."""
    den = 1
    for k in groups:
        den = den * k // math.gcd(den, k)
    top = sum(a * (den // k) for k, a in groups.items())
    return Fraction(top, den * d)
