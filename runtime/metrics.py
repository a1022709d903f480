"""metrics.json of a run (keys fixed by the issue; documented in docs/runtime.md)."""

from __future__ import annotations

import numpy as np

from .publish import TOOL
from .simulate import Result


def _columns(res: Result, k: int) -> tuple[np.ndarray, np.ndarray]:
    """State columns (2n,) of agent index k's (q, qd) and of what it synchronizes to: its own
    hedged reference copy x_m for a leader, its predecessor's (q, qd) for a follower."""
    lay, n = res.layout, res.layout.n
    own = np.arange(lay.off[k], lay.off[k] + 2 * n)
    if lay.leader[k]:
        sl = res.scenario.system.offsets(True)
        base = lay.off[k] + 2 * n
        target = np.concatenate([np.arange(base + sl["qm"].start, base + sl["qm"].stop),
                                 np.arange(base + sl["qdm"].start, base + sl["qdm"].stop)])
    else:
        j = lay.ids.index(lay.pred[k])
        target = np.arange(lay.off[j], lay.off[j] + 2 * n)
    return own, target


def _norms(y: np.ndarray, own: np.ndarray, target: np.ndarray, n: int) -> np.ndarray:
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


def estimates_bounded(res: Result) -> bool:
    """Every estimate finite at every sample, and none still growing: the largest |estimate| over
    the last 10 % of the horizon is at most 1.01 times the largest before it."""
    K = len(res.t)
    cut = max(1, int(0.9 * K))
    # Column extremes of the whole state in four contiguous reductions (max |x| = max(max x,
    # -min x) exactly; a NaN propagates through max/min, an Inf stays infinite), then per block.
    parts = [res.y[:cut], res.y[cut:]]
    ext = [(p.max(axis=0), p.min(axis=0)) if len(p) else None for p in parts]
    for k in range(len(res.layout.ids)):
        o = res.layout.off[k] + 2 * res.layout.n
        blk = slice(o, o + res.layout.est_len[k])
        peak = []
        for e in ext:
            if e is None:
                peak.append(0.0)
                continue
            hi, lo = e[0][blk], e[1][blk]
            if not (np.all(np.isfinite(hi)) and np.all(np.isfinite(lo))):
                return False
            peak.append(float(max(hi.max(initial=0.0), -lo.min(initial=0.0), 0.0)))
        if peak[1] > 1.01 * peak[0] + 1e-12:
            return False
    return True


def all_errors(res: Result, which: list[int] | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
    """:func:`errors` of every agent index (or of ``which``), in that order: one gather and one
    reduction over all agents (a campaign computes them for every run)."""
    n = res.layout.n
    ks = list(range(len(res.layout.ids))) if which is None else which
    cols = [_columns(res, k) for k in ks]
    own = np.concatenate([c[0] for c in cols])
    target = np.concatenate([c[1] for c in cols])
    ref = np.tile(np.arange(2 * n), len(ks))
    # One gather of the columns used (rows of y are long: most of a row is estimates), then
    # the same differences on the small copy (same bits).
    used, pos = np.unique(np.concatenate([own, target, ref]), return_inverse=True)
    sub = np.take(res.y, used, axis=1)
    own, target, ref = np.split(pos, [len(own), len(own) + len(target)])
    both = _norms(sub, np.concatenate([own, own]), np.concatenate([target, ref]), n)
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
            "integrator": res.integrator, "mu": float(sc.mu),
            "t_final": t_f, "window_s": float(sc.window),
            "wall_s": float(res.wall_s), "estimates_bounded": bool(estimates_bounded(res)),
            "agents": agents}
