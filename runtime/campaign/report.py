"""Campaign report: PNG figures, one Markdown summary (``report.md``) linking them, its numbers
in ``report.json`` and one self-contained ``report.html`` (runtime/campaign/htmlreport.py).

Figures: empirical CDFs and histograms of the network-wide metrics (peak |tau_c| / tau_max,
saturated fraction, final and RMS sync error) per group (sweep cell), pass rates with 95 % Wilson
intervals, and scatter plots of each metric against the dispersed inputs of largest |Spearman
rank correlation|. The summary lists pass rates, statuses and the worst runs with their ids.
"""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .spec import Campaign

METRICS = {  # column -> (label, log scale, criterion attribute)
    "m.peak_tau_c_ratio": ("peak |τ_c| / τ_max", True, "tau_c_ratio"),
    "m.max_saturated_fraction": ("max saturated time fraction", False, None),
    "m.max_final_error": ("max final sync error", True, None),
    "m.max_rms_error": ("max RMS sync error, last window", True, "rms_sync_error"),
}
RATIOS = (1.0, 1.5, 2.0, 5.0)


def wilson(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """95 % Wilson score interval of a proportion k/n ((0, 1) for n = 0)."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, mid - half), min(1.0, mid + half)


def groups(df: pd.DataFrame) -> list[tuple[str, pd.DataFrame]]:
    """('all runs', df), per value of each sweep key when there are several, and one group per
    sweep cell (label 'key=value, ...')."""
    keys = [c for c in df.columns if c.startswith("sweep.")]
    out = [("all runs", df)]
    if len(keys) > 1:  # marginals first (e.g. per structure over every tolerance)
        for k in keys:
            for v, g in df.groupby(k, sort=True):
                out.append((f"{k[6:]}={v:g}" if isinstance(v, float) else f"{k[6:]}={v}", g))
    if keys:
        for vals, g in df.groupby(keys, sort=True):
            vals = vals if isinstance(vals, tuple) else (vals,)
            out.append((", ".join(f"{k[6:]}={v:g}" if isinstance(v, float) else f"{k[6:]}={v}"
                                  for k, v in zip(keys, vals, strict=True)), g))
    return out


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def NullFormatter():  # noqa: N802 - the matplotlib class, imported lazily
    """matplotlib's NullFormatter (no minor tick labels on log axes)."""
    from matplotlib.ticker import NullFormatter as F

    return F()


def MaxNLocator(n: int):  # noqa: N802 - the matplotlib class, imported lazily
    """matplotlib's MaxNLocator (at most ``n`` ticks: readable small input values)."""
    from matplotlib.ticker import MaxNLocator as L

    return L(n)


def _dkw(n: int) -> float:
    from .analysis import dkw

    return dkw(n)


def _threshold(camp: Campaign, attr: str | None) -> float | None:
    return getattr(camp.criteria, attr) if attr else None


def _cdf_hist(camp: Campaign, ok: pd.DataFrame, path: Path, cdf: bool) -> None:
    plt = _plt()
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5))
    for ax, (col, (label, log, attr)) in zip(axes.flat, METRICS.items(), strict=True):
        for name, g in groups(ok):
            x = np.sort(g[col].to_numpy(float))
            x = x[np.isfinite(x)]
            if log:
                x = np.maximum(x, 1e-12)
            if not len(x):
                continue
            style = {"lw": 2.0, "color": "k"} if name == "all runs" else {"lw": 1.0}
            if cdf:
                f = np.arange(len(x) + 1) / len(x)
                ax.step(np.r_[x[0], x], f, where="post", label=name, **style)
                if name == "all runs":  # the simultaneous 95 % DKW band of this CDF
                    eps = _dkw(len(x))
                    ax.fill_between(np.r_[x[0], x], np.clip(f - eps, 0, 1),
                                    np.clip(f + eps, 0, 1), step="post", color="k", alpha=0.12,
                                    lw=0, label=f"95 % DKW band (±{eps:.3f})")
            else:
                bins = np.geomspace(x.min(), x.max() * 1.0001, 40) if log and x.max() > x.min() \
                    else 40
                ax.hist(x, bins=bins, histtype="step", label=name, **style)
        thr = _threshold(camp, attr)
        if thr is not None:
            ax.axvline(thr, color="r", ls="--", lw=1, label=f"criterion {thr:g}")
        if log:
            ax.set_xscale("log")
            ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel(label)
        ax.set_ylabel("fraction of runs ≤ x" if cdf else "runs")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"{camp.name}: {'empirical CDFs' if cdf else 'histograms'} over {len(ok)} "
                 "completed runs", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def pass_table(camp: Campaign, df: pd.DataFrame) -> list[dict]:
    """Per group and criterion (and 'all'): passed, runs, rate, Wilson 95 % interval."""
    rows = []
    for name, g in groups(df):
        for c in [f"pass.{n}" for n in camp.criteria.names()] + ["pass"]:
            k, n = int(g[c].astype(bool).sum()), len(g)
            lo, hi = wilson(k, n)
            rows.append({"group": name, "criterion": c[5:] or "all criteria", "passed": k,
                         "runs": n, "rate": k / n if n else float("nan"), "lo": lo, "hi": hi})
    return rows


def _pass_plot(camp: Campaign, rows: list[dict], path: Path) -> None:
    plt = _plt()
    crit = list(dict.fromkeys(r["criterion"] for r in rows))
    grp = list(dict.fromkeys(r["group"] for r in rows))
    fig, ax = plt.subplots(figsize=(min(16, max(7, 0.8 * len(grp) * len(crit) / 2)), 5))
    w = 0.8 / len(crit)
    for j, c in enumerate(crit):
        rs = [next(r for r in rows if r["group"] == g and r["criterion"] == c) for g in grp]
        x = np.arange(len(grp)) + j * w
        rate = np.array([r["rate"] for r in rs])
        err = np.maximum(0.0, np.array([[r["rate"] - r["lo"] for r in rs],   # rounding at 0, 1
                                        [r["hi"] - r["rate"] for r in rs]]))
        ax.bar(x, rate, w, yerr=err, capsize=3, label=c)
    ax.set_xticks(np.arange(len(grp)) + 0.4 - w / 2, grp, fontsize=8, rotation=10)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("pass rate (95 % Wilson interval)")
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    ax.set_title(f"{camp.name}: pass rates", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def influence(ok: pd.DataFrame, col: str, top: int = 3) -> list[tuple[str, float]]:
    """The ``top`` input columns of largest |Spearman rank correlation| with metric ``col``."""
    ins = [c for c in ok.columns if (c.startswith("in.") or c.startswith("sweep."))
           and pd.api.types.is_numeric_dtype(ok[c]) and ok[c].nunique() > 1]
    y = ok[col].rank()
    cors = [(c, float(ok[c].rank().corr(y))) for c in ins]
    cors = [(c, r) for c, r in cors if math.isfinite(r)]
    return sorted(cors, key=lambda cr: -abs(cr[1]))[:top]


def _scatter(camp: Campaign, ok: pd.DataFrame, path: Path) -> dict[str, list]:
    plt = _plt()
    fig, axes = plt.subplots(len(METRICS), 3, figsize=(12, 3.0 * len(METRICS)), squeeze=False)
    found = {}
    for i, (col, (label, log, attr)) in enumerate(METRICS.items()):
        inf = influence(ok, col)
        found[col] = inf
        for j in range(3):
            ax = axes[i, j]
            if j >= len(inf):
                ax.axis("off")
                continue
            c, r = inf[j]
            good = ok["pass"].astype(bool)
            for sel, color, lab in ((good, "tab:blue", "pass"), (~good, "tab:red", "fail")):
                ax.scatter(ok.loc[sel, c], ok.loc[sel, col], s=6, color=color, label=lab,
                           alpha=0.6)
            if log:
                ax.set_yscale("log")
                ax.yaxis.set_minor_formatter(NullFormatter())
            if c.startswith("sweep."):
                ax.set_xscale("log")
                ax.xaxis.set_minor_formatter(NullFormatter())
            else:
                ax.xaxis.set_major_locator(MaxNLocator(4))
            thr = _threshold(camp, attr)
            if thr is not None:
                ax.axhline(thr, color="r", ls="--", lw=1)
            ax.set_xlabel(f"{c}  (ρ = {r:+.2f})", fontsize=8)
            ax.set_ylabel(label, fontsize=8)
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"{camp.name}: metrics against the most influential inputs (Spearman ρ)",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return found


def graded_rows(df: pd.DataFrame) -> list[dict]:
    """Graded claims per group: P(peak |tau_c| <= x tau_max) for x in RATIOS, and jointly with
    synchronization when the campaign checks it, each with its 95 % Wilson interval [lo, hi]
    and the simultaneous 95 % DKW band [band_lo, band_hi] of the peak's CDF (a failed run
    counts as not passing)."""
    from .analysis import graded

    sync = "pass.rms_sync_error" in df.columns
    out = []
    for name, g in groups(df):
        ok = g[g["status"] == "ok"]
        peak = ok["m.peak_tau_c_ratio"].to_numpy(float)
        cases = [(False, peak)]
        if sync:
            synced = ok["pass.rms_sync_error"].astype(bool).to_numpy()
            cases.append((True, np.where(synced, peak, np.inf)))
        for with_sync, v in cases:
            for r in graded(v, RATIOS, n=len(g)):
                out.append({"group": name, "x": r.x, "synchronized": with_sync,
                            "claim": f"peak ≤ {r.x:g} τ_max" + (" and synchronized"
                                                                if with_sync else ""),
                            "passed": r.k, "runs": r.n, "p": r.p, "lo": r.lo, "hi": r.hi,
                            "band_lo": r.band_lo, "band_hi": r.band_hi})
    return out


def graded_lines(df: pd.DataFrame) -> list[str]:
    """:func:`graded_rows` as a Markdown table."""
    lines = ["| group | claim | runs | P | 95 % Wilson | 95 % DKW band |",
             "|---|---|---|---|---|---|"]
    for r in graded_rows(df):  # per group: the peak alone, then with synchronization
        lines.append(f"| {r['group']} | {r['claim']} | {r['passed']}/{r['runs']} | "
                     f"{r['p']:.3f} | [{r['lo']:.3f}, {r['hi']:.3f}] | "
                     f"[{r['band_lo']:.3f}, {r['band_hi']:.3f}] |")
    return lines


def sobol_results(camp: Campaign, df: pd.DataFrame) -> tuple[dict, str]:
    """Sobol indices per metric of a designed campaign ({} and why, when they cannot be had:
    a run missing or failed, a metric not finite)."""
    from .analysis import sobol_from_values

    n = camp.sobol_n
    assert n is not None
    by_id = df.set_index("run_id")
    if len(by_id.index.intersection(range(camp.runs))) < camp.runs:
        return {}, f"{camp.runs - len(by_id)} of the design's {camp.runs} runs are not stored"
    bad = by_id.loc[list(range(camp.runs)), "status"] != "ok"
    if bad.any():
        return {}, f"{int(bad.sum())} runs did not complete (e.g. run {int(bad.idxmax())})"
    names = tuple(d.key for d in camp.dispersions)
    out = {}
    for col in METRICS:
        v = by_id.loc[list(range(camp.runs)), col].to_numpy(float)
        if not np.all(np.isfinite(v)):
            continue
        blocks = [v[k * n:(k + 1) * n] for k in range(len(names) + 2)]
        out[col] = sobol_from_values(blocks[0], blocks[1], blocks[2:], names)
    return out, "" if out else "no metric is finite in every run"


def _sobol_plot(res: dict, path: Path) -> None:
    plt = _plt()
    fig, axes = plt.subplots(1, len(res), figsize=(4.2 * len(res), 3.8), squeeze=False)
    for ax, (col, r) in zip(axes[0], res.items(), strict=True):
        x = np.arange(len(r.names))
        for off, val, ci, lab in ((-0.18, r.first, r.first_ci, "first order S_i"),
                                  (0.18, r.total, r.total_ci, "total S_Ti")):
            ax.bar(x + off, val, 0.36, label=lab,
                   yerr=np.abs(np.stack([val - ci[:, 0], ci[:, 1] - val])), capsize=3)
        ax.set_xticks(x, [nm.replace("agents.", "") for nm in r.names], rotation=20, fontsize=8)
        ax.set_ylabel("Sobol index (95 % bootstrap)")
        ax.set_xlabel("dispersed quantity")
        ax.set_title(METRICS[col][0], fontsize=9)
        ax.grid(alpha=0.3, axis="y")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


# Every file the report writes into the results folder (campaign --fresh removes these alone).
FILES = ("report.md", "report.json", "report.html", "cdf.png", "histograms.png",
         "pass_rates.png", "scatter.png", "sobol.png")


def provenance() -> dict[str, Any]:
    """elsync's version and, in a git checkout, the commit of the code writing the report (and
    whether tracked files differ from it)."""
    from elsync.derive.version import __version__

    root = Path(__file__).resolve().parents[2]
    out: dict[str, Any] = {"version": __version__, "commit": None, "dirty": None}
    if not (root / ".git").exists():
        return out
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                              text=True, timeout=10, check=False)
        if head.returncode == 0:
            out["commit"] = head.stdout.strip()
            st = subprocess.run(["git", "-C", str(root), "status", "--porcelain",
                                 "--untracked-files=no"], capture_output=True, text=True,
                                timeout=10, check=False)
            out["dirty"] = bool(st.stdout.strip()) if st.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        pass
    return out


def _clean(v: Any) -> Any:
    """JSON-safe: numpy scalars to Python, non-finite floats to None, recursively."""
    if isinstance(v, dict):
        return {str(k): _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if isinstance(v, np.ndarray):
        return _clean(v.tolist())
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def _rare_section(camp: Campaign, all_df: pd.DataFrame, folder: Path) -> tuple[dict, list[str]]:
    """The rare-event estimate replayed from the stored rows: (JSON part, Markdown lines)."""
    from .errors import StoreError
    from .rare import LEVEL, replay

    r = camp.rare
    assert r is not None
    what = f"P(m.{r.metric} > {r.threshold:g})"
    md = ["", "## Rare event (subset simulation)", ""]
    per_level = all_df[LEVEL].value_counts().sort_index() if LEVEL in all_df.columns else {}
    try:
        est = replay(camp, all_df, str(folder))
    except StoreError as exc:
        md.append(f"{what}: not available: {exc}")
        return {"metric": r.metric, "threshold": r.threshold, "p0": r.p0, "n": r.n,
                "reached": False, "p": None, "runs": len(all_df), "error": str(exc)}, md
    doc = est.as_dict()
    doc["level_rows"] = [{"level": j, "metric_level": lv,
                          "runs": int(per_level.get(j, 0)) if len(per_level) else 0}
                         for j, lv in enumerate(est.levels)]
    if est.estimate is None:
        md.append(f"{what}: no level reached the threshold in {r.max_levels} levels "
                  f"({est.runs} runs): below about p0^{r.max_levels} = {est.bound:.1e} if the "
                  "chains explored the space (not a proven bound).")
    else:
        e = est.estimate
        md.append(f"**{what} = {e.p:.4g}**, coefficient of variation {e.cov:.3f} (Au and "
                  "Beck's, chain correlation neglected: a lower bound), "
                  f"{est.runs} runs, {e.levels} levels; p0 = {r.p0:g}, {r.n} samples per level.")
    md += ["", "| level | metric level | runs |", "|---|---|---|"]
    md += [f"| {x['level']} | {x['metric_level']:.4g} | {x['runs']} |" for x in doc["level_rows"]]
    md += ["", f"Level j's metric level b_j has P(metric > b_j) = p0^j; the last is the "
           f"threshold. Replayed from the {len(all_df)} stored runs (`rare.level`, `rare.u[i]`)."]
    return doc, md


def summary(camp: Campaign, df: pd.DataFrame, rows: list[dict], figs: list[str],
            sobol: tuple[dict, str] | None, rare: dict | None, all_df: pd.DataFrame,
            library: str | None) -> dict[str, Any]:
    """The report's numbers (``report.json``, and what ``report.html`` shows); ``df`` the runs
    summarised (a rare-event campaign's level 0), ``all_df`` every stored run."""
    from .dispersion import run_seed

    ok = df[df["status"] == "ok"]
    kind = "rare event" if camp.rare else "Sobol design" if camp.sobol_n else "independent runs"
    doc: dict[str, Any] = {
        "campaign": camp.name, "description": camp.description, "base": camp.base,
        "kind": kind, "runs": len(all_df), "runs_summarised": len(df),
        "runs_ok": int((all_df["status"] == "ok").sum()),
        "seed": camp.seed,
        "run_seeds": f"run i: SeedSequence({camp.seed}, spawn_key=(i,)); run 0: "
                     f"{run_seed(camp.seed, 0)}",
        "digest": camp.digest(), "library": library, "elsync": provenance(),
        "criteria": {k: getattr(camp.criteria, k) for k in camp.criteria.names()},
        "window_s": camp.criteria.window, "pass_rates": rows,
        "graded": graded_rows(df) if len(ok) else [], "dkw_halfwidth": _dkw(len(df)),
        "statuses": [{"status": str(s), "runs": int(k)}
                     for s, k in df["status"].value_counts().items()],
        "figures": figs, "sobol": None, "rare": rare}
    if camp.rare is not None:
        doc["note"] = (f"A rare-event campaign's chains are conditional samples: the graded "
                       f"claims, pass rates and figures are over level 0's {len(df)} "
                       "independent runs only.")
    if sobol is not None:
        res, why = sobol
        doc["sobol"] = {"n": camp.sobol_n, "why": why, "indices": {
            col: {"names": list(r.names), "first": r.first, "total": r.total,
                  "first_ci": r.first_ci, "total_ci": r.total_ci} for col, r in res.items()}}
    return _clean(doc)


def write_report(camp: Campaign, folder: Path, df: pd.DataFrame) -> Path:
    """Write the figures, ``report.md``, ``report.json`` and the self-contained
    ``report.html`` into ``folder``; returns the Markdown path."""
    from . import htmlreport

    folder = Path(folder)
    all_df, rare_doc = df, None
    rare_md: list[str] = []
    if camp.rare is not None:
        from .rare import LEVEL

        rare_doc, rare_md = _rare_section(camp, df, folder)
        df = df[df[LEVEL] == 0] if LEVEL in df.columns else df.iloc[:0]
    ok = df[df["status"] == "ok"]
    figs = []
    if len(ok):
        _cdf_hist(camp, ok, folder / "cdf.png", True)
        _cdf_hist(camp, ok, folder / "histograms.png", False)
        figs += ["cdf.png", "histograms.png"]
    rows = pass_table(camp, df)
    _pass_plot(camp, rows, folder / "pass_rates.png")
    figs.append("pass_rates.png")
    inf = _scatter(camp, ok, folder / "scatter.png") if len(ok) > 2 else {}
    if inf:
        figs.append("scatter.png")
    md = [f"# Campaign `{camp.name}`", "", camp.description, "",
          f"Base scenario `{camp.base}`, {len(all_df)} runs stored, master seed {camp.seed}. "
          f"Reproduce: `elsync campaign run {camp.name}"
          f"{'' if camp.rare else f' --runs {len(df)}'}`; one run: "
          f"`elsync campaign rerun {camp.name} RUN_ID`.", *rare_md, "",
          *([f"The sections below are over level 0's {len(df)} independent runs (the chains' "
             "runs are conditional samples).", ""] if camp.rare else []),
          "## Pass rates (95 % Wilson intervals; a failed run counts as not passing)", "",
          "| group | criterion | passed | rate | 95 % interval |", "|---|---|---|---|---|"]
    md += [f"| {r['group']} | {r['criterion']} | {r['passed']}/{r['runs']} | {r['rate']:.3f} | "
           f"[{r['lo']:.3f}, {r['hi']:.3f}] |" for r in rows]
    md += ["", "Criteria: " + ", ".join(f"{k} = {getattr(camp.criteria, k)}" for k in
                                        camp.criteria.names()) + f" (window {camp.criteria.window}"
           " s).", "", "## Graded claims (how likely is \"nearly\")", "",
           "P(peak |τ_c| ≤ x τ_max) per group, alone and with synchronization; the DKW band is "
           "simultaneous over every x (the shaded band of the CDF figure).", ""]
    md += graded_lines(df) if len(ok) else ["no completed run"]
    md += ["", "## Statuses", "", "| status | runs |", "|---|---|"]
    md += [f"| {s} | {k} |" for s, k in df["status"].value_counts().items()]
    bad = df[df["status"] != "ok"].head(10)
    for _, r in bad.iterrows():
        md.append(f"- run {int(r['run_id'])}: {r['status']}: {r['error']}")
    md += ["", "## Worst runs", ""]
    for col, (label, _, _) in METRICS.items():
        if len(ok):
            w = ok.nlargest(5, col)
            md.append(f"- {label}: " + ", ".join(f"run {int(i)} ({v:.3g})" for i, v in
                                                  zip(w["run_id"], w[col], strict=True)))
    sob = None
    if camp.sobol_n is not None:
        res, why = sob = sobol_results(camp, df)
        md += ["", f"## Sobol indices (Saltelli design, n = {camp.sobol_n}, one group per "
               "dispersion; 95 % bootstrap intervals)", ""]
        if res:
            _sobol_plot(res, folder / "sobol.png")
            figs.append("sobol.png")
            md += ["| metric | dispersion | first order S_i | total S_Ti |", "|---|---|---|---|"]
            for col, r in res.items():
                for i, name in enumerate(r.names):
                    md.append(f"| {METRICS[col][0]} | `{name}` | {r.first[i]:.3f} "
                              f"[{r.first_ci[i, 0]:.3f}, {r.first_ci[i, 1]:.3f}] | "
                              f"{r.total[i]:.3f} [{r.total_ci[i, 0]:.3f}, "
                              f"{r.total_ci[i, 1]:.3f}] |")
        else:
            md.append(f"not available: {why}")
    md += ["", "## Most influential inputs (|Spearman ρ|)", ""]
    for col, lst in inf.items():
        md.append(f"- {METRICS[col][0]}: " + ", ".join(f"`{c}` ({r:+.2f})" for c, r in lst))
    md += ["", "## Figures", ""] + [f"![{f}]({f})" for f in figs]
    path = folder / "report.md"
    path.write_text("\n".join(md) + "\n")
    from .store import read_marker

    doc = summary(camp, df, rows, figs, sob, rare_doc, all_df,
                  (read_marker(folder) or {}).get("library"))
    (folder / "report.json").write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n")
    (folder / "report.html").write_text(htmlreport.render(doc, folder), encoding="utf-8")
    return path
