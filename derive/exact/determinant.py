"""Exact determinants, adjugates and fraction-free inverses in the ring of :mod:`derive.exact.ring`.

Laplace expansion along the columns with every minor memoized by its (row set, first column):
division-free, so exact for any entries the ring holds (symbols, sin/cos and other applied
functions as independent generators, inverse generators 1/b). For n x n it forms at most
n 2^(n-1) minors, each a short sum of products (n = 6: 192), far cheaper than SymPy's
Berkowitz with ``dotprodsimp`` on trigonometric or rational entries.
"""

from __future__ import annotations

import math

import sympy as sp

from .ring import BudgetExceeded, ExponentOverflow, Poly, Ring

Matrix = list[list[Poly]]


class Minors:
    """Minors of one square matrix N over the ring, memoized.

    ``minor(rows, cols)`` is det N[rows, cols] for a sorted tuple of rows and a tuple of columns
    of the same length.
    """

    def __init__(self, R: Ring, N: Matrix) -> None:
        self.R, self.N = R, N
        self._memo: dict[tuple[tuple[int, ...], tuple[int, ...]], Poly] = {}

    def minor(self, rows: tuple[int, ...], cols: tuple[int, ...]) -> Poly:
        """det N[rows, cols], expanded along the first of ``cols``."""
        if not rows:
            return self.R.one()
        key = (rows, cols)
        hit = self._memo.get(key)
        if hit is not None:
            return hit
        c, rest = cols[0], cols[1:]
        out = self.R.zero()
        for k, r in enumerate(rows):
            entry = self.N[r][c]
            if not entry:
                continue
            sub = self.minor(rows[:k] + rows[k + 1 :], rest)
            if sub:
                term = entry * sub
                out.accumulate(-term if k % 2 else term)
        self._memo[key] = out
        return out

    def det(self) -> Poly:
        """det N."""
        n = len(self.N)
        return self.minor(tuple(range(n)), tuple(range(n)))

    def adjugate(self) -> Matrix:
        """adj N (n x n): adj[i][j] = (-1)^(i+j) det N without row j and column i."""
        n = len(self.N)
        everything = tuple(range(n))
        out = []
        for i in range(n):
            cols = everything[:i] + everything[i + 1 :]
            row = []
            for j in range(n):
                m = self.minor(everything[:j] + everything[j + 1 :], cols)
                row.append(-m if (i + j) % 2 else m)
            out.append(row)
        return out


FACTOR_TERMS = 100  # determinants up to this many terms are factored (see _ring_inverse)


def inverse(M: sp.MatrixBase) -> tuple[sp.ImmutableMatrix, sp.Expr]:
    """Fraction-free inverse: returns (A, d) with M^-1 = A / d, A and d without common denominators
    beyond those of M's entries (M = N / c with polynomial N, M^-1 = c adj(N) / det(N)).

    N, det N and adj N are computed exactly in the ring of :mod:`derive.exact.ring`
    (:mod:`derive.exact.determinant`): c = prod_b b^K_b over the entries' symbolic denominator bases
    b (K_b the highest power of 1/b in any entry) times the lcm of their number denominators (of a
    polynomial entry only when it is a single term, as ``sp.fraction(sp.cancel(e))`` has it, so
    that polynomial M gives the same A and d as SymPy's Berkowitz); det N is factored when it
    has at most FACTOR_TERMS terms. Entries the ring cannot hold fall back to SymPy."""
    if M.rows == 1:
        num, den = sp.fraction(sp.cancel(M[0, 0]))
        return sp.ImmutableMatrix([[den]]), num
    try:
        return _balanced(*_ring_inverse(M))
    except (TypeError, BudgetExceeded, ExponentOverflow):
        return _balanced(*_sympy_inverse(M))


# A polynomial factor with a number coefficient beyond 2^BALANCE_BITS (a URDF's many-digit
# decimals: det N ~ 1e49 x det M once M's denominators are cleared) is scaled by a power of two:
# A / d is unchanged, and its float32 C no longer overflows (3.4e38) on constants whose ratio is
# moderate. The shipped systems' inverses are far below it (unchanged).
BALANCE_BITS = 64


def _magnitude(e: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    """(k, e') with e = k e', every polynomial factor of e' with largest |coefficient| in
    [1, 2) (scaled by powers of two) and k the number coefficient times those powers."""
    coeff, factors = e.as_coeff_mul()
    k, out = sp.Rational(coeff), []
    for f in factors:
        base, exp = f.as_base_exp()
        if base.is_Add and exp.is_Integer and exp > 0:
            top = max(abs(t.as_coeff_Mul()[0]) for t in base.args)
            bits = int(top.p).bit_length() - int(top.q).bit_length()
            base = sp.expand(base / sp.Integer(2) ** bits)
            k *= sp.Integer(2) ** (bits * int(exp))
        out.append(base**exp)
    return k, sp.Mul(*out)


def _balanced(A: sp.ImmutableMatrix, d: sp.Expr) -> tuple[sp.ImmutableMatrix, sp.Expr]:
    """(A, d) with the scale of d's coefficients moved into A when it exceeds BALANCE_BITS."""
    def big(e: sp.Expr) -> bool:
        return any(abs(n.p) >> BALANCE_BITS or abs(n.q) >> BALANCE_BITS
                   for n in sp.sympify(e).atoms(sp.Rational))

    if not (big(d) or any(big(e) for e in A)):
        return A, d
    kd, dd = _magnitude(d)
    entries = []
    for e in A:
        ke, ee = _magnitude(e)
        entries.append(ke / kd * ee)
    return sp.ImmutableMatrix(A.rows, A.cols, entries), dd


def _ring_inverse(M: sp.MatrixBase) -> tuple[sp.ImmutableMatrix, sp.Expr]:
    from .algebra import has_symbolic_denominator  # late: algebra re-exports inverse

    R = Ring()
    P = [[R.conv(M[r, c]) for c in range(M.cols)] for r in range(M.rows)]
    target = {k: max(p.degree(k) for row in P for p in row) for k in R.bases}
    scale = 1
    for e, p in zip(M, (p for row in P for p in row), strict=True):
        if has_symbolic_denominator(e):
            k = p.d
        else:
            k = 1 if e.is_Add else int(sp.fraction(e)[1])
        scale = scale * k // math.gcd(scale, k)
    N = [[R.clear_powers(p, target)[0].scale(scale) for p in row] for row in P]
    if any(R.used(p) & set(R.bases) for row in N for p in row):
        raise TypeError("nested denominators")  # a base holding a denominator itself
    c = sp.Integer(scale) * sp.Mul(*[R.bases[k] ** K for k, K in sorted(target.items()) if K])
    minors = Minors(R, N)
    det_poly = minors.det()
    det = R.expr(det_poly)
    # SymPy's factor takes seconds to minutes on the larger trigonometric determinants (5-link
    # arm: 180 terms, 4.5 s); above FACTOR_TERMS only the number and monomial content is pulled
    # out (any exact form serves the certificates and the code).
    det = sp.factor(det) if len(det_poly) <= FACTOR_TERMS else sp.factor_terms(det)
    adj = sp.Matrix([[R.expr(p) for p in row] for row in minors.adjugate()])
    return sp.ImmutableMatrix(adj * c), det


def _sympy_inverse(M: sp.MatrixBase) -> tuple[sp.ImmutableMatrix, sp.Expr]:
    """:func:`inverse` with SymPy's cancel and Berkowitz (any entries)."""
    from .algebra import expand  # late: algebra re-exports inverse
    dens = [sp.fraction(sp.cancel(e))[1] for e in M]
    c = sp.lcm_list(dens) if dens else sp.Integer(1)
    N = (M * c).applyfunc(sp.cancel)
    det = sp.factor(expand(N.det(method="berkowitz")))  # expand: sp.expand, in SymEngine
    adj = N.adjugate(method="berkowitz").applyfunc(expand)
    return sp.ImmutableMatrix(adj * c), det
