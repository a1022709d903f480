"""Exact determinants and adjugates of polynomial matrices in the ring of :mod:`derive.ring`.

Laplace expansion along the columns with every minor memoized by its (row set, first column):
division-free, so exact for any entries the ring holds (symbols, sin/cos and other applied
functions as independent generators, inverse generators 1/b). For n x n it forms at most
n 2^(n-1) minors, each a short sum of products (n = 6: 192), far cheaper than SymPy's
Berkowitz with ``dotprodsimp`` on trigonometric or rational entries.
"""

from __future__ import annotations

from .ring import Poly, Ring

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
