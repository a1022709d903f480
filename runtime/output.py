"""Write a run into out/<scenario>/: whole or not at all, only over elsync's own folders."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from elsync.derive.publish import checkpoint

from . import plots, publish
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


def write(res: Result, out_dir: Path, figures: bool = True, root: Path | None = None) -> dict:
    """Write metrics.json, trajectories.npz and the PNGs as the folder ``out_dir``; returns the
    metrics. ``out_dir`` must be new, empty or elsync's (publish.check_target) and, with
    ``root``, inside ``root``. Built in a temp folder and swapped in whole (runtime.publish);
    on any error the previous tree is left as it was. OS errors become OutputError."""
    target = publish.inside(out_dir, root) if root is not None else Path(out_dir)
    target = publish.check_target(target)
    m = metrics(res)
    with publish.building(target) as tmp:
        checkpoint.reached("simulate:tmp-created")
        data: dict[str, Any] = arrays(res)
        np.savez_compressed(tmp / "trajectories.npz", **data)
        if figures:
            plots.states(res, tmp / "states.png")
            checkpoint.reached("simulate:figures")
            plots.inputs(res, True, tmp / "inputs_leaders.png")
            plots.inputs(res, False, tmp / "inputs_followers.png")
            plots.error_plot(res, tmp / "errors.png")
        (tmp / "metrics.json").write_text(json.dumps(m, indent=2) + "\n")
    return m
