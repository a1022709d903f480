"""Estimators of campaign analysis (issue 26), each checked on a problem with a known answer
(tests/test_campaign_analysis.py):

- :func:`dkw`: the Dvoretzky-Kiefer-Wolfowitz half-width of a simultaneous confidence band of an
  empirical CDF (Massart's constant): P(sup |F_n - F| > eps) <= 2 exp(-2 n eps^2);
- :func:`graded`: P(metric <= x) at thresholds x, with the DKW band (simultaneous over every x)
  and the pointwise Wilson interval;
- :func:`stop_reached`: the sequential stopping rule of ``[stop] width``;
- :func:`sobol`: first-order and total Sobol indices of grouped inputs (Saltelli design, Jansen's
  estimators through SciPy's ``sobol_indices``) with bootstrap intervals;
- :func:`subset_simulation`: a small failure probability P(g(U) <= 0), U standard normal, by
  subset simulation (Au and Beck 2001, component-wise Metropolis), with its coefficient of
  variation and the number of evaluations spent.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats

from .report import wilson


def dkw(n: int, alpha: float = 0.05) -> float:
    """Half-width eps of the (1 - alpha) DKW band of an empirical CDF of n samples."""
    if n <= 0:
        return 1.0
    return math.sqrt(math.log(2.0 / alpha) / (2.0 * n))


@dataclass(frozen=True)
class Graded:
    """P(metric <= x) over n runs: the estimate, the simultaneous DKW band [band_lo, band_hi]
    (holds for every x at once) and the pointwise Wilson interval [lo, hi]."""

    x: float
    k: int
    n: int
    p: float
    band_lo: float
    band_hi: float
    lo: float
    hi: float


def graded(values: Sequence[float] | np.ndarray, xs: Sequence[float], n: int | None = None,
           alpha: float = 0.05) -> list[Graded]:
    """P(value <= x) for each x; ``n``: the runs (default len(values); runs that did not
    complete count as not passing)."""
    v = np.asarray(values, float)
    n = len(v) if n is None else n
    eps = dkw(n, alpha)
    out = []
    for x in xs:
        k = int(np.sum(v <= x))
        p = k / n if n else float("nan")
        lo, hi = wilson(k, n)
        out.append(Graded(float(x), k, n, p, max(0.0, p - eps), min(1.0, p + eps), lo, hi))
    return out


def stop_reached(k: int, n: int, width: float) -> bool:
    """True when the 95 % Wilson interval of k/n is at most ``width`` wide."""
    lo, hi = wilson(k, n)
    return n > 0 and hi - lo <= width


@dataclass(frozen=True)
class Sobol:
    """First-order and total indices per group, with (1 - alpha) bootstrap intervals."""

    names: tuple[str, ...]
    first: np.ndarray
    total: np.ndarray
    first_ci: np.ndarray   # (groups, 2)
    total_ci: np.ndarray
    evaluations: int


def saltelli_design(groups: Sequence[int], n: int, rng: np.random.Generator
                    ) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """A, B (n x D uniforms) and, per group g, AB_g: A with group g's columns taken from B.
    ``groups``: the number of scalar inputs of each group (D = their sum)."""
    d = int(sum(groups))
    a, b = rng.random((n, d)), rng.random((n, d))
    ab, start = [], 0
    for size in groups:
        m = a.copy()
        m[:, start:start + size] = b[:, start:start + size]
        ab.append(m)
        start += size
    return a, b, ab


def sobol(f: Callable[[np.ndarray], np.ndarray], groups: dict[str, int], n: int,
          rng: np.random.Generator, alpha: float = 0.05, resamples: int = 999) -> Sobol:
    """Sobol indices of f (rows of uniforms in [0, 1)^D -> one output per row) for inputs in
    ``groups`` (name -> scalar inputs; a group's inputs move together), from n (a power of 2)
    base rows: n (groups + 2) evaluations of f."""
    if n < 2 or n & (n - 1):
        raise ValueError(f"n must be a power of 2, got {n}")
    a, b, ab = saltelli_design(list(groups.values()), n, rng)
    return sobol_from_values(f(a), f(b), [f(m) for m in ab], tuple(groups), alpha, resamples)


def sobol_from_values(f_a: Any, f_b: Any, f_ab: Sequence[Any], names: tuple[str, ...],
                      alpha: float = 0.05, resamples: int = 999) -> Sobol:
    """Sobol indices from the outputs at the design's A rows, B rows and AB_g rows (each n
    values, the same row order): what a designed campaign stores."""
    fa, fb = np.asarray(f_a, float)[None, :], np.asarray(f_b, float)[None, :]
    fab = np.stack([np.asarray(v, float)[None, :] for v in f_ab])
    n = fa.shape[1]
    res = stats.sobol_indices(func={"f_A": fa, "f_B": fb, "f_AB": fab}, n=n)
    boot = res.bootstrap(confidence_level=1 - alpha, n_resamples=resamples)

    def ci(c: Any) -> np.ndarray:
        return np.stack([np.ravel(c.low), np.ravel(c.high)], axis=1)

    return Sobol(names, np.ravel(res.first_order), np.ravel(res.total_order),
                 ci(boot.first_order.confidence_interval),
                 ci(boot.total_order.confidence_interval), n * (len(names) + 2))


@dataclass(frozen=True)
class RareEvent:
    """A subset-simulation estimate: p, its coefficient of variation (Au and Beck's estimate,
    chain correlation neglected, so a lower bound), levels, evaluations of g, and the
    intermediate thresholds of g (the last one 0)."""

    p: float
    cov: float
    levels: int
    evaluations: int
    thresholds: tuple[float, ...]


class NotReached(ValueError):
    """Subset simulation ended at ``max_levels`` without reaching g <= 0: P is below about
    ``bound`` = p0^max_levels (if the chains explored the space)."""

    def __init__(self, max_levels: int, p0: float, evaluations: int,
                 thresholds: tuple[float, ...]) -> None:
        self.bound = p0 ** max_levels
        self.evaluations = evaluations
        self.thresholds = thresholds
        super().__init__(f"no failure reached in {max_levels} levels (p < {self.bound:.1e})")


def subset_steps(dim: int, rng: np.random.Generator, n: int = 1000, p0: float = 0.1,
                 max_levels: int = 20, spread: float = 1.0
                 ) -> Generator[tuple[int, np.ndarray], np.ndarray, RareEvent]:
    """Subset simulation as a coroutine: it yields (level, rows of U to evaluate) and is sent
    g of those rows; it returns the :class:`RareEvent` (or raises :class:`NotReached`). The
    rows of one yield are independent (level 0's n samples; one Metropolis step of every
    chain), so a driver may evaluate them in parallel; the draws depend only on ``rng`` and
    the values sent, so the same values give the same rows and estimate whoever evaluates
    them. A chain's candidate equal to its current state (no component accepted) is not
    evaluated again (g is a function of U: its value is the current one)."""
    u = rng.standard_normal((n, dim))
    y = np.asarray((yield 0, u), float)
    calls, p, var_sum, levels = n, 1.0, 0.0, 0
    thresholds: list[float] = []
    n_seed = max(1, int(round(p0 * n)))
    while True:
        order = np.argsort(y, kind="stable")
        b = float(y[order[n_seed - 1]])
        if b <= 0.0:
            k = int(np.sum(y <= 0.0))
            pf = k / n
            var_sum += (1 - pf) / (pf * n) if k else 0.0
            return RareEvent(p * pf, math.sqrt(var_sum), levels + 1, calls,
                             tuple(thresholds + [0.0]))
        if levels >= max_levels:
            raise NotReached(max_levels, p0, calls, tuple(thresholds))
        thresholds.append(b)
        p *= n_seed / n
        var_sum += (1 - p0) / (p0 * n)
        seeds, ys = u[order[:n_seed]], y[order[:n_seed]]
        steps = int(math.ceil(n / n_seed))
        chains_u, chains_y = [seeds], [ys]
        cur, cur_y = seeds.copy(), ys.copy()
        for _ in range(steps - 1):
            cand = cur.copy()
            prop = cur + rng.uniform(-spread, spread, cur.shape)
            ratio = np.exp(-0.5 * (prop ** 2 - cur ** 2))
            take = rng.random(cur.shape) < np.minimum(1.0, ratio)
            cand[take] = prop[take]
            moved = take.any(axis=1)
            cy = cur_y.copy()
            if moved.any():
                cy[moved] = np.asarray((yield levels + 1, cand[moved]), float)
                calls += int(moved.sum())
            ok = cy <= b
            cur[ok], cur_y[ok] = cand[ok], cy[ok]
            chains_u.append(cur.copy())
            chains_y.append(cur_y.copy())
        u = np.concatenate(chains_u)[:n]
        y = np.concatenate(chains_y)[:n]
        levels += 1


def subset_simulation(g: Callable[[np.ndarray], np.ndarray], dim: int, rng: np.random.Generator,
                      n: int = 1000, p0: float = 0.1, max_levels: int = 20,
                      spread: float = 1.0) -> RareEvent:
    """P(g(U) <= 0) for U ~ N(0, I_dim); g maps rows (m x dim) to m values. Each level keeps the
    p0 n samples of smallest g as seeds of Markov chains (component-wise Metropolis with a
    uniform proposal of half-width ``spread``) until the level reaches g <= 0
    (:func:`subset_steps` evaluated here, in order; :class:`NotReached` after ``max_levels``
    conditional levels)."""
    steps = subset_steps(dim, rng, n, p0, max_levels, spread)
    try:
        _, rows = next(steps)
        while True:
            _, rows = steps.send(np.asarray(g(rows), float))
    except StopIteration as stop:
        return stop.value
