"""metrics.json of a run (keys fixed by the issue; documented in docs/runtime.md)."""

from __future__ import annotations

import numpy as np

from .publish import TOOL
from .simulate import Result


def errors(res: Result, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Error norms (K,) of agent index k: (synchronization error, error to the unhedged reference).

    Synchronization error: leaders against their own hedged reference copy x_m, followers
    against their predecessor; Euclidean norm of the 2n-vector (q, qd) difference.
    """
    lay = res.layout
    q, qd = res.agent_q(k)
    if lay.leader[k]:
        qm, qdm = res.hedged(k)
    else:
        qm, qdm = res.agent_q(lay.ids.index(lay.pred[k]))
    q0, qd0 = res.reference()
    sync = np.sqrt(np.sum((q - qm) ** 2, axis=1) + np.sum((qd - qdm) ** 2, axis=1))
    ref = np.sqrt(np.sum((q - q0) ** 2, axis=1) + np.sum((qd - qd0) ** 2, axis=1))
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


def all_errors(res: Result) -> list[tuple[np.ndarray, np.ndarray]]:
    """:func:`errors` of every agent index, in layout order."""
    return [errors(res, k) for k in range(len(res.layout.ids))]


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
