"""Figures of a run (layouts of the paper's Figures 4-9); every figure names its integrator."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .metrics import errors
from .simulate import Result

MAX_AGENTS = 12  # figures show at most this many agents (large synthetic networks)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def label(res: Result, velocity: bool, i: int) -> str:
    """Axis label of coordinate (or velocity) i from the system's layout: "name (unit)"."""
    s = res.scenario.system
    name = (s.qd_labels if velocity else s.q_labels)[i]
    unit = (s.qd_units if velocity else s.q_units)[i]
    return f"{name} ({unit})" if unit else name


def states(res: Result, path: Path) -> None:
    """q and qd of the reference (black dashed) and every agent (Figures 4 and 7)."""
    plt = _plt()
    n = res.layout.n
    fig, axes = plt.subplots(2, n, figsize=(4.2 * n, 6.5), sharex=True, squeeze=False)
    q0, qd0 = res.reference()
    for k, aid in enumerate(res.layout.ids[:MAX_AGENTS]):
        q, qd = res.agent_q(k)
        for i in range(n):
            axes[0, i].plot(res.t, q[:, i], lw=0.9, label=f"agent {aid}")
            axes[1, i].plot(res.t, qd[:, i], lw=0.9)
    for i in range(n):
        axes[0, i].plot(res.t, q0[:, i], "k--", lw=1.2, label="reference")
        axes[1, i].plot(res.t, qd0[:, i], "k--", lw=1.2)
        axes[0, i].set_ylabel(label(res, False, i))
        axes[1, i].set_ylabel(label(res, True, i))
        axes[1, i].set_xlabel("t (s)")
    axes[0, 0].legend(fontsize=7, ncol=2)
    _finish(fig, res, "states", path)


def inputs(res: Result, leaders: bool, path: Path) -> None:
    """tau_c (black dashed), tau (blue), ±tau_max (red), ±(tau_max - delta) (green) per axis
    (Figures 5, 6, 8, 9)."""
    plt = _plt()
    sc, lay = res.scenario, res.layout
    ks = [k for k in range(len(lay.ids)) if lay.leader[k] == leaders][:MAX_AGENTS]
    n = lay.n
    if not ks:
        return
    fig, axes = plt.subplots(len(ks), n, figsize=(4.2 * n, 2.3 * len(ks)), sharex=True,
                             squeeze=False)
    for row, k in enumerate(ks):
        tc, ta = res.signal("tau_c", k), res.signal("tau", k)
        for i in range(n):
            ax = axes[row, i]
            ax.plot(res.t, tc[:, i], "k--", lw=0.9, label="τ_c")
            ax.plot(res.t, ta[:, i], "b", lw=0.9, label="τ")
            for s in (1, -1):
                ax.axhline(s * sc.tau_max[i], color="r", lw=0.8)
                ax.axhline(s * (sc.tau_max[i] - sc.delta[i]), color="g", lw=0.8)
            lim = 3 * sc.tau_max[i]
            if np.abs(tc[:, i]).max() > lim:
                ax.set_ylim(-lim, lim)
                ax.text(0.99, 0.02, f"|τ_c| peak {np.abs(tc[:, i]).max():.3g} (clipped)",
                        transform=ax.transAxes, ha="right", fontsize=7)
            ax.set_ylabel(f"agent {lay.ids[k]} τ[{sc.system.q_labels[i]}]", fontsize=8)
    for i in range(n):
        axes[-1, i].set_xlabel("t (s)")
    axes[0, 0].legend(fontsize=7)
    _finish(fig, res, "inputs of the " + ("leaders" if leaders else "followers"), path)


def error_plot(res: Result, path: Path) -> None:
    """Synchronization error norms (solid) and errors to the unhedged reference (dotted), log."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 5))
    for k, aid in enumerate(res.layout.ids[:MAX_AGENTS]):
        sync, ref = errors(res, k)
        tgt = "x_m (hedged)" if res.layout.leader[k] else f"agent {res.layout.pred[k]}"
        line, = ax.semilogy(res.t, np.maximum(sync, 1e-16), lw=0.9,
                            label=f"agent {aid} vs {tgt}")
        ax.semilogy(res.t, np.maximum(ref, 1e-16), ":", color=line.get_color(), lw=0.8)
    ax.set_xlabel("t (s)")
    ax.set_ylabel(f"|e| ({2 * res.layout.n}-vector norm)")
    ax.legend(fontsize=7, ncol=2, title="dotted: vs unhedged reference", title_fontsize=7)
    _finish(fig, res, "synchronization errors", path)


def _finish(fig, res: Result, what: str, path: Path) -> None:
    sc = res.scenario
    fig.suptitle(f"{sc.name} ({sc.system.name}, {sc.structure} estimates, μ = {sc.mu:g}): "
                 f"{what}\nintegrator: {res.integrator}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    _plt().close(fig)
