"""Rare events of a campaign (issue 26): P(metric > threshold) by subset simulation over the
campaign's dispersions, against brute force.

The dispersions' draws are a standard normal vector U (one block per dispersion, as in a Sobol
design: :func:`runtime.campaign.dispersion.group_sizes`), mapped to each distribution through
Phi(U) and its inverse CDF (:class:`runtime.campaign.design.UniformSource`); a failed run
(status other than ok) counts as a failure. Chains depend on the previous level's results, so
these runs are evaluated here, in this process, not stored as run ids."""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
from scipy import stats

from .analysis import RareEvent, subset_simulation
from .design import UniformSource
from .dispersion import apply_one, group_sizes, run_seed
from .evaluate import run
from .spec import Campaign


def _row(camp: Campaign, u: np.ndarray, sizes: list[int], k: int) -> dict:
    raw = copy.deepcopy(camp.base_raw)
    inputs: dict = {}
    cuts = np.cumsum([0, *sizes])
    for i, d in enumerate(camp.dispersions):
        src = UniformSource(stats.norm.cdf(u[cuts[i]:cuts[i + 1]]))
        apply_one(d, raw, src, camp.n, inputs, camp.name)  # type: ignore[arg-type]
    return run(camp, k, (raw, inputs, run_seed(camp.seed, k)))[0]


@dataclass(frozen=True)
class Exceedance:
    """P(metric > threshold): subset simulation's estimate, or brute force's k / n."""

    metric: str
    threshold: float
    estimate: RareEvent | None
    k: int = 0
    n: int = 0


def limit_state(camp: Campaign, metric: str, threshold: float):
    """g(U) = threshold - metric(U) (<= 0: failure), one campaign run per row of U; its dim."""
    sizes = group_sizes(camp)
    counter = {"k": 0}

    def g(rows: np.ndarray) -> np.ndarray:
        out = np.empty(len(rows))
        for j, u in enumerate(rows):
            r = _row(camp, u, sizes, counter["k"])
            counter["k"] += 1
            v = r.get(metric)
            out[j] = -np.inf if r["status"] != "ok" or v is None else threshold - float(v)
        return out

    return g, int(sum(sizes))


def subset(camp: Campaign, metric: str, threshold: float, n: int = 200, p0: float = 0.2,
           seed: int = 0) -> Exceedance:
    """Subset simulation of P(metric > threshold) with n samples per level."""
    g, dim = limit_state(camp, metric, threshold)
    est = subset_simulation(g, dim, np.random.default_rng([camp.seed, seed]), n=n, p0=p0,
                            spread=1.0)
    return Exceedance(metric, threshold, est)


def brute(camp: Campaign, metric: str, threshold: float, n: int, seed: int = 1) -> Exceedance:
    """Brute force: n independent runs."""
    g, dim = limit_state(camp, metric, threshold)
    y = g(np.random.default_rng([camp.seed, seed]).standard_normal((n, dim)))
    return Exceedance(metric, threshold, None, int(np.sum(y <= 0)), n)
