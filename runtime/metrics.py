"""metrics.json of a run (keys fixed by the issue; documented in docs/runtime.md)."""

from __future__ import annotations

import numpy as np

from . import native
from .publish import TOOL
from .scenario import Scenario
from .simulate import Layout, Result


def _columns(lay: Layout, sc: Scenario, k: int) -> tuple[np.ndarray, np.ndarray]:
    """State columns (2n,) of agent index k's (q, qd) and of what it synchronizes to: its own
    hedged reference copy x_m for a leader, its predecessor's (q, qd) for a follower."""
    n = lay.n
    own = np.arange(lay.off[k], lay.off[k] + 2 * n)
    if lay.leader[k]:
        sl = sc.system.offsets(True)
        base = lay.off[k] + 2 * n
        target = np.concatenate([np.arange(base + sl["qm"].start, base + sl["qm"].stop),
                                 np.arange(base + sl["qdm"].start, base + sl["qdm"].stop)])
    else:
        j = lay.ids.index(lay.pred[k])
        target = np.arange(lay.off[j], lay.off[j] + 2 * n)
    return own, target


def norms(y: np.ndarray, own: np.ndarray, target: np.ndarray, n: int) -> np.ndarray:
    """Euclidean norm over the last axis pair (q part, then qd part, each summed in order)."""
    d = (y[:, own] - y[:, target]).reshape(len(y), -1, 2, n)
    s = (d ** 2).sum(axis=3)
    return np.sqrt(s[..., 0] + s[..., 1])


def errors(res: Result, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Error norms (K,) of agent index k: (synchronization error, error to the unhedged reference).

    Synchronization error: leaders against their own hedged reference copy x_m, followers
    against their predecessor; Euclidean norm of the 2n-vector (q, qd) difference.
    """
    sync, ref = all_errors(res, [k])[0]
    return sync, ref


BOUNDED_CUT = 0.9  # estimates_bounded compares the last 10 % of the samples with the rest


def _cut(K: int) -> int:
    return max(1, int(BOUNDED_CUT * K))


def _error_columns(res: Result) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """State columns (own, target, ref), each (N * 2n,), of every agent's error norms."""
    return error_columns(res.layout, res.scenario)


def error_columns(lay: Layout, sc: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """State columns (own, target, ref), each (N * 2n,), of every agent's error norms: with
    :func:`norms` of y (K, D) they give the (K, N) synchronization and to-reference errors."""
    n = lay.n
    cols = [_columns(lay, sc, k) for k in range(len(lay.ids))]
    own = np.concatenate([c[0] for c in cols])
    target = np.concatenate([c[1] for c in cols])
    return own, target, np.tile(np.arange(2 * n), len(cols))


def scan(res: Result) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """One pass over the sampled states in C (runtime.native.scan), computed once per result
    (kept in ``res.extra``): (XXH64 of y, column extremes and finiteness (2, 3, D) over the first
    90 % / last 10 % of the samples, the columns the error norms use (U,), y at them (K, U))."""
    if "scan" not in res.extra:
        own, target, ref = _error_columns(res)
        used = np.unique(np.concatenate([own, target, ref]))
        lib = native.load(res.scenario.system.name, res.scenario.system.folder)
        digest, ext, take = native.scan(lib, res.y, _cut(len(res.t)), used)
        res.extra["scan"] = (digest, ext, used, take)
    return res.extra["scan"]


def bounded(ext: np.ndarray, lay: Layout, K: int) -> bool:
    """:func:`estimates_bounded` from ``ext`` (2, 3, D) of K samples (runtime.native.scan: per
    segment [0, cut) and [cut, K), cut = max(1, int(0.9 K)): column max, min, finiteness sum)."""
    segments = ext[:1] if K <= _cut(K) else ext
    for k in range(len(lay.ids)):
        o = lay.off[k] + 2 * lay.n
        blk = slice(o, o + lay.est_len[k])
        peak = [0.0, 0.0]
        for s, (hi, lo, fin) in enumerate(segments):
            if not np.all(np.isfinite(fin[blk])):
                return False
            peak[s] = float(max(hi[blk].max(initial=0.0), -lo[blk].min(initial=0.0), 0.0))
        if peak[1] > 1.01 * peak[0] + 1e-12:
            return False
    return True


def estimates_bounded(res: Result) -> bool:
    """Every estimate finite at every sample, and none still growing: the largest |estimate| over
    the last 10 % of the horizon is at most 1.01 times the largest before it. From the column
    extremes and finiteness sums of the whole state (:func:`scan`; max |x| = max(max x, -min x)
    exactly)."""
    return bounded(scan(res)[1], res.layout, len(res.t))


def all_errors(res: Result, which: list[int] | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
    """:func:`errors` of every agent index (or of ``which``), in that order: one gather and one
    reduction over all agents (a campaign computes them for every run)."""
    n, N = res.layout.n, len(res.layout.ids)
    ks = list(range(N)) if which is None else which
    # The columns used, gathered once by scan (rows of y are long: most of a row is estimates),
    # then the same differences on the small copy (same bits).
    _, _, used, sub = scan(res)
    own, target, ref = (np.searchsorted(used, c).reshape(N, 2 * n)[ks].ravel()
                        for c in _error_columns(res))
    both = norms(sub, np.concatenate([own, own]), np.concatenate([target, ref]), n)
    sync, to_ref = both[:, :len(ks)], both[:, len(ks):]
    return [(sync[:, i], to_ref[:, i]) for i in range(len(ks))]


def metrics(res: Result, errs: list[tuple[np.ndarray, np.ndarray]] | None = None) -> dict:
    """The metrics dictionary (JSON-serializable). ``errs``: :func:`all_errors` of ``res`` when
    the caller has them already."""
    errs = all_errors(res) if errs is None else errs
    sc, lay = res.scenario, res.layout
    t_f = float(res.t[-1])
    last = res.t >= t_f - 10.0
    win = res.t >= t_f - sc.window
    agents = {}
    for k, aid in enumerate(lay.ids):
        sync, ref = errs[k]
        pk = res.peaks[k]
        agents[str(aid)] = {
            "role": "leader" if lay.leader[k] else "follower",
            "predecessor": int(lay.pred[k]),
            "max_abs_tau_c": float(pk[1]),
            "max_abs_tau": float(pk[2]),
            "max_abs_plant_input": float(pk[3]),
            "saturated_fraction": float(pk[4] / t_f) if t_f > 0 else 0.0,
            "final_error": float(sync[-1]),
            "rms_error_last_10s": float(np.sqrt(np.mean(sync[last] ** 2))),
            "rms_error_window": float(np.sqrt(np.mean(sync[win] ** 2))),
            "final_error_to_reference": float(ref[-1]),
        }
    return {"tool": TOOL, "scenario": sc.name, "system": sc.system.name,
            "structure": sc.structure, "unproved_checks": list(sc.unproved),
            "unphysical_agents": list(sc.unphysical),
            "integrator": res.integrator, "mu": float(sc.mu),
            "t_final": t_f, "window_s": float(sc.window),
            "wall_s": float(res.wall_s), "estimates_bounded": bool(estimates_bounded(res)),
            "agents": agents}
