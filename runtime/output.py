"""Write a run into out/<scenario>/ atomically (a temp folder renamed at the end)."""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path

import numpy as np

from . import plots
from .metrics import metrics
from .simulate import Result


def arrays(res: Result) -> dict[str, np.ndarray]:
    """Named trajectories for the NPZ: t (K,), raw y (K, D) and sig (K, S), reference and, per
    agent id, q, qd, tau_ad, tau_c, tau, u (K, n) and the estimate block est (K, L)."""
    q0, qd0 = res.reference()
    n = res.layout.n
    out = {"t": res.t, "y": res.y, "sig": res.sig, "q_ref": q0, "qd_ref": qd0,
           "q_d": res.sig[:, :n], "r": res.sig[:, n:2 * n],
           "ids": np.array(res.layout.ids), "pred": np.array(res.layout.pred),
           "peaks": res.peaks}
    for k, aid in enumerate(res.layout.ids):
        q, qd = res.agent_q(k)
        out[f"q_{aid}"], out[f"qd_{aid}"] = q, qd
        for name in ("tau_ad", "tau_c", "tau", "u"):
            out[f"{name}_{aid}"] = res.signal(name, k)
        out[f"est_{aid}"] = res.estimates(k)
        if res.layout.leader[k]:
            out[f"qm_{aid}"], out[f"qdm_{aid}"] = res.hedged(k)
    return out


def write(res: Result, out_dir: Path, figures: bool = True) -> dict:
    """Write metrics.json, trajectories.npz and the PNGs into ``out_dir``; returns the metrics."""
    out_dir = Path(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    m = metrics(res)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}-", dir=out_dir.parent))
    try:
        (tmp / "metrics.json").write_text(json.dumps(m, indent=2) + "\n")
        np.savez_compressed(tmp / "trajectories.npz", **arrays(res))
        if figures:
            plots.states(res, tmp / "states.png")
            plots.inputs(res, True, tmp / "inputs_leaders.png")
            plots.inputs(res, False, tmp / "inputs_followers.png")
            plots.error_plot(res, tmp / "errors.png")
        if out_dir.exists():
            shutil.rmtree(out_dir)
        tmp.rename(out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return m
