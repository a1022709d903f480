"""Designed campaigns (issue 26): the dispersions' draws taken from a Saltelli design instead of
independent generators, so a campaign's runs give Sobol indices of its dispersed quantities.

``[analysis] sobol = true, n = N`` (a power of 2): each dispersion is one group (all its scalar
draws move together). Run ids 0..N-1 are the rows of A, N..2N-1 those of B, then one block of N
per group g: A with group g's columns taken from B. Row r of A is ``default_rng([seed, 0, r])``'s
uniforms, of B ``default_rng([seed, 1, r])``'s: a run's inputs depend on its id alone, so a
designed campaign resumes like any other. The uniforms enter each distribution through its
inverse CDF (:class:`UniformSource`, a stand-in for the generator the dispersions draw from).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy import stats


class UniformSource:
    """Draws from given uniforms in [0, 1), in order, through inverse CDFs: what the dispersion
    code asks of a numpy Generator (uniform, normal, choice)."""

    def __init__(self, u: np.ndarray) -> None:
        self.u = np.asarray(u, float)
        self.used = 0

    def _take(self, size: Any) -> np.ndarray:
        shape = (size,) if isinstance(size, int) else tuple(size)
        k = int(np.prod(shape))
        if self.used + k > len(self.u):
            raise IndexError(f"the design row has {len(self.u)} values, {self.used + k} asked")
        out = self.u[self.used:self.used + k].reshape(shape)
        self.used += k
        return out

    def uniform(self, low: float, high: float, size: Any) -> np.ndarray:
        return low + (high - low) * self._take(size)

    def normal(self, loc: float, scale: float, size: Any) -> np.ndarray:
        # clipped away from 0 and 1: a design point never maps to an infinite value
        return loc + scale * stats.norm.ppf(np.clip(self._take(size), 1e-12, 1 - 1e-12))

    def choice(self, k: int, size: Any, p: Any = None) -> np.ndarray:
        cdf = np.cumsum(np.full(k, 1.0 / k) if p is None else np.asarray(p, float))
        return np.minimum(np.searchsorted(cdf / cdf[-1], self._take(size), side="right"), k - 1)


class Counter(UniformSource):
    """Counts the uniforms a dispersion asks for (its group size), returning central values."""

    def __init__(self) -> None:
        super().__init__(np.zeros(0))

    def _take(self, size: Any) -> np.ndarray:
        shape = (size,) if isinstance(size, int) else tuple(size)
        self.used += int(np.prod(shape))
        return np.full(shape, 0.5)


def block(run_id: int, n: int) -> tuple[str, int, int | None]:
    """(matrix, row, group) of a run id: ("A", r, None), ("B", r, None) or ("AB", r, g)."""
    b, r = divmod(run_id, n)
    if b == 0:
        return "A", r, None
    if b == 1:
        return "B", r, None
    return "AB", r, b - 2


def row(seed: int, run_id: int, n: int, sizes: list[int]) -> list[np.ndarray]:
    """The design row of a run, split per group (dispersion)."""
    which, r, g = block(run_id, n)
    total = sum(sizes)
    a = np.random.default_rng([seed, 0, r]).random(total)
    b = np.random.default_rng([seed, 1, r]).random(total)
    u = a if which == "A" else b if which == "B" else a.copy()
    if which == "AB":
        assert g is not None
        start = sum(sizes[:g])
        u[start:start + sizes[g]] = b[start:start + sizes[g]]
    cuts = np.cumsum([0, *sizes])
    return [u[cuts[k]:cuts[k + 1]] for k in range(len(sizes))]


def runs(n: int, groups: int) -> int:
    """Runs of a Sobol design of n base rows over ``groups`` groups."""
    return n * (groups + 2)


def check_n(n: int) -> bool:
    return n >= 2 and n & (n - 1) == 0 and math.log2(n) <= 20
