"""Rare events of a campaign (issue 26): P(metric > threshold) by subset simulation over the
campaign's dispersions, against brute force; and the driver of rare-event campaigns
(``[analysis] rare = {...}``, ``elsync campaign run``).

The dispersions' draws are a standard normal vector U (one block per dispersion, as in a Sobol
design: :func:`runtime.campaign.dispersion.group_sizes`), mapped to each distribution through
Phi(U) and its inverse CDF (:class:`runtime.campaign.design.UniformSource`); a failed run
(status other than ok) counts as a failure.

A rare-event campaign's run ids are the evaluations of subset simulation in the order the
algorithm asks for them (:func:`runtime.campaign.analysis.subset_steps`): level 0's n samples,
then each Metropolis step of every chain. The rows of one step are independent, so they are
evaluated in parallel (Dask tasks on the campaign's cluster, or in this process); each row is
stored as it finishes, with its level and its U (columns ``rare.level``, ``rare.u[i]``). The
algorithm's draws depend only on the master seed and the values it is given, so a resumed
campaign replays the stored rows (checking each stored U against the one asked for, bit for bit)
and evaluates only the rest: the same seed gives the same estimate in process, on a cluster or
resumed, and the report recomputes it from the stored rows alone.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import stats

from .analysis import NotReached, RareEvent, subset_simulation, subset_steps
from .design import UniformSource
from .dispersion import apply_one, group_sizes, run_seed
from .errors import StoreError
from .evaluate import run
from .spec import Campaign, Rare

LEVEL = "rare.level"
U = "rare.u"  # rare.u[i]: the standard normal draws of the run


def realize_u(camp: Campaign, u: np.ndarray, k: int, sizes: list[int] | None = None
              ) -> tuple[dict[str, Any], dict[str, Any], int]:
    """(scenario table, recorded inputs, seed) of the point U = ``u`` (run id ``k``)."""
    sizes = group_sizes(camp) if sizes is None else sizes
    raw = copy.deepcopy(camp.base_raw)
    inputs: dict = {}
    cuts = np.cumsum([0, *sizes])
    for i, d in enumerate(camp.dispersions):
        src = UniformSource(stats.norm.cdf(u[cuts[i]:cuts[i + 1]]))
        apply_one(d, raw, src, camp.n, inputs, camp.name)  # type: ignore[arg-type]
    return raw, inputs, run_seed(camp.seed, k)


def _row(camp: Campaign, u: np.ndarray, sizes: list[int], k: int) -> dict:
    return run(camp, k, realize_u(camp, u, k, sizes))[0]


def run_points(camp: Campaign, items: list[tuple[int, int, list[float]]]) -> list[dict]:
    """Rows of the points (run id, level, U) (one Dask task): each a campaign row with its
    ``rare.level`` and ``rare.u[i]``."""
    sizes = group_sizes(camp)
    out = []
    for k, level, u in items:
        row = _row(camp, np.asarray(u, float), sizes, k)
        row[LEVEL] = level
        row.update({f"{U}[{i}]": float(x) for i, x in enumerate(u)})
        out.append(row)
    return out


def margin(row: dict | Any, metric: str, threshold: float) -> float:
    """g of a row: threshold - metric (<= 0: the event); -inf for a run that did not complete."""
    v = row.get(metric)
    if row["status"] != "ok" or v is None or not np.isfinite(v):
        return -np.inf
    return threshold - float(v)


def stored_u(row: dict | Any, dim: int) -> np.ndarray:
    """The U of a stored row."""
    return np.array([row[f"{U}[{i}]"] for i in range(dim)], float)


@dataclass
class Progress:
    """What :func:`drive` did: runs evaluated now, runs replayed from the store, wall time."""

    evaluated: int = 0
    replayed: int = 0
    wall_s: float = 0.0
    rows: dict[int, dict] = field(default_factory=dict)


@dataclass(frozen=True)
class Estimate:
    """A rare-event campaign's answer: the estimate (None when no level reached the
    threshold: then P is below about ``bound`` = p0^max_levels if the chains explored the
    space, not a proven bound), the runs it took, the metric levels (threshold - b_j of each
    intermediate level, then the threshold)."""

    rare: Rare
    estimate: RareEvent | None
    runs: int
    levels: tuple[float, ...]
    bound: float | None = None

    def as_dict(self) -> dict[str, Any]:
        r, e = self.rare, self.estimate
        return {"metric": r.metric, "threshold": r.threshold, "p0": r.p0, "n": r.n,
                "max_levels": r.max_levels, "spread": r.spread, "reached": e is not None,
                "p": e.p if e else None, "cov": e.cov if e else None,
                "levels": e.levels if e else None, "runs": self.runs,
                "metric_levels": list(self.levels), "p_below_about": self.bound}


Evaluator = Callable[[list[tuple[int, int, list[float]]]], Iterable[dict]]


def rng_of(camp: Campaign) -> np.random.Generator:
    """The algorithm's generator: the master seed's (the same as :func:`subset`'s)."""
    return np.random.default_rng([camp.seed, 0])


def drive(camp: Campaign, dim: int, stored: dict[int, dict], evaluate: Evaluator | None,
          progress: Progress | None = None, folder: str = "") -> Estimate:
    """Run subset simulation for ``camp`` (a rare-event campaign), U of dimension ``dim``:
    rows already in ``stored`` (run id -> row) are replayed (their U must equal the one asked
    for; ``folder``: where they are, for errors), the others are passed to ``evaluate`` (None:
    :class:`StoreError`, the report's replay of an incomplete campaign), whose rows are added
    to ``stored``."""
    rare = camp.rare
    assert rare is not None
    metric = f"m.{rare.metric}"
    prog = progress or Progress()
    t0 = time.perf_counter()
    steps = subset_steps(dim, rng_of(camp), rare.n, rare.p0, rare.max_levels, rare.spread)
    k = 0
    try:
        level, rows = next(steps)
        while True:
            ids = list(range(k, k + len(rows)))
            k += len(rows)
            missing = []
            for i, u in zip(ids, rows, strict=True):
                if i in stored:
                    if not np.array_equal(stored_u(stored[i], dim), u):
                        raise StoreError(folder, f"run {i} is stored with other draws than "
                                         "subset simulation asks for (another seed or "
                                         "version): use --fresh")
                    prog.replayed += 1
                else:
                    missing.append((i, level, u.tolist()))
            if missing:
                if evaluate is None:
                    raise StoreError(folder, f"run {missing[0][0]} (level {level}) is not "
                                     "stored: the estimate needs it; run the campaign to "
                                     "finish it")
                for row in evaluate(missing):
                    stored[int(row["run_id"])] = row
                    prog.evaluated += 1
                lost = [i for i, _, _ in missing if i not in stored]
                if lost:
                    raise StoreError(folder, f"runs {lost[:10]} could not be run (lost "
                                     "tasks); run the same command to retry them")
            y = np.array([margin(stored[i], metric, rare.threshold) for i in ids])
            level, rows = steps.send(y)
    except StopIteration as stop:
        est: RareEvent = stop.value
        prog.wall_s = time.perf_counter() - t0
        return Estimate(rare, est, k, tuple(rare.threshold - b for b in est.thresholds))
    except NotReached as nr:
        prog.wall_s = time.perf_counter() - t0
        return Estimate(rare, None, k, tuple(rare.threshold - b for b in nr.thresholds),
                        nr.bound)


def dimension(camp: Campaign) -> int:
    """The number of standard normal draws of one run (needs the system: ``camp.n``)."""
    return int(sum(group_sizes(camp)))


def replay(camp: Campaign, df: Any, folder: str = "") -> Estimate:
    """The estimate from the stored rows alone (nothing simulated, nothing compiled; the
    dimension is read from the rows' ``rare.u[i]`` columns)."""
    dim = sum(1 for c in df.columns if c.startswith(f"{U}["))
    rows = {int(r["run_id"]): r for r in df.to_dict("records")}
    return drive(camp, dim, rows, None, folder=folder)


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
            out[j] = margin(r, metric, threshold)
        return out

    return g, int(sum(sizes))


def subset(camp: Campaign, metric: str, threshold: float, n: int = 200, p0: float = 0.2,
           seed: int = 0, spread: float = 1.0, max_levels: int = 20) -> Exceedance:
    """Subset simulation of P(metric > threshold) with n samples per level, in this process.
    With ``seed`` 0 it is the estimate of the rare-event campaign of the same keys."""
    g, dim = limit_state(camp, metric, threshold)
    est = subset_simulation(g, dim, np.random.default_rng([camp.seed, seed]), n=n, p0=p0,
                            spread=spread, max_levels=max_levels)
    return Exceedance(metric, threshold, est)


def brute(camp: Campaign, metric: str, threshold: float, n: int, seed: int = 1) -> Exceedance:
    """Brute force: n independent runs."""
    g, dim = limit_state(camp, metric, threshold)
    y = g(np.random.default_rng([camp.seed, seed]).standard_normal((n, dim)))
    return Exceedance(metric, threshold, None, int(np.sum(y <= 0)), n)
