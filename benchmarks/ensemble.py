"""Spreads of the paper's headline numbers (``make ensemble``; README, docs/runtime.md).

The paper's runs start saturated, and a saturated adaptive loop is sensitive: one run's peak
|tau_c| can move with the integrator's tolerance or with the last bit of an initial state. A
headline number is therefore reported over an ensemble, not as one run's value: for each paper
scenario (mu = 1, mu = 100) and estimate structure, every integrator setting of ``SETTINGS``
(DOPRI5 at 6 tolerances, RK4 at 3 fixed steps) times ``--perturbations`` initial states
(perturbation 0: the scenario's; k > 0: every q0 and qd0 entry of every agent moved by -1, 0 or
+1 ulp in a fixed pattern of k). Printed per (scenario, structure): median [min - max] of each
number and how many runs hold each claim; then the peak per integrator setting. ``--json``
writes every run. The runtime's trajectories are the same bits on every host (docs/runtime.md,
"Reproducibility"), so these tables are too.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from elsync.runtime.metrics import metrics
from elsync.runtime.scenario import Scenario, load
from elsync.runtime.simulate import simulate

SETTINGS = [("dopri5", {"rtol": r, "atol": r * 1e-3}) for r in
            (1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10)] + \
           [("rk4", {"dt": dt}) for dt in (1e-4, 5e-5, 2e-5)]
SHIPPED = ("dopri5", {"rtol": 1e-6, "atol": 1e-9})
SYNC = 1e-2  # the synchronization threshold of tests/test_scenario_paper.py
SCENARIOS = ("paper_mu1", "paper_mu100")


def label(method: str, opts: dict) -> str:
    """Human-readable setting: rtol with atol, or the fixed step."""
    if method == "rk4":
        return f"RK4 dt = {opts['dt']:g} s"
    return f"DOPRI5 rtol {opts['rtol']:g}, atol {opts['atol']:g}"


def _nudge(x: np.ndarray, k: int, salt: int) -> np.ndarray:
    """``x`` with entry i moved by ((k * 7 + salt * 3 + i) mod 3) - 1 ulps (k = 0: unchanged)."""
    if k == 0:
        return x
    out = np.array(x, dtype=float)
    for i in range(out.size):
        step = (k * 7 + salt * 3 + i) % 3 - 1
        if step:
            out.flat[i] = np.nextafter(out.flat[i], np.inf if step > 0 else -np.inf)
    return out


def perturbed(sc: Scenario, k: int) -> Scenario:
    """``sc`` with the agents' initial states moved by last bits (perturbation ``k``)."""
    agents = [dataclasses.replace(a, q0=_nudge(a.q0, k, 2 * j), qd0=_nudge(a.qd0, k, 2 * j + 1))
              for j, a in enumerate(sc.agents)]
    return dataclasses.replace(sc, agents=agents)


def one_run(job: tuple) -> dict:
    """Simulate one ensemble member and reduce it to the headline numbers."""
    name, structure, method, opts, k, t_final, generated = job
    sc = load(name, {"integrator": {"method": method, **opts},
                     "estimates": {"structure": structure},
                     "output": {"t_final": t_final}}, generated=generated)
    sc = perturbed(sc, k)
    row = {"scenario": name, "structure": structure, "setting": label(method, opts),
           "perturbation": k}
    try:
        m = metrics(simulate(sc))
    except Exception as exc:  # noqa: BLE001 - a failed member is a row of the ensemble
        return {**row, "error": str(exc)}
    tm = float(sc.tau_max.max())
    ag = m["agents"]
    rms = max(a["rms_error_last_10s"] for a in ag.values())
    final = max(a["final_error_to_reference"] for a in ag.values())
    return {**row,
            "peak_tau_c": max(a["max_abs_tau_c"] for a in ag.values()) / tm,
            "peak_tau_c_2": ag["2"]["max_abs_tau_c"] / tm,
            "peak_tau_c_5": ag["5"]["max_abs_tau_c"] / tm,
            "peak_tau": max(a["max_abs_tau"] for a in ag.values()),
            "plant_input_2": ag["2"]["max_abs_plant_input"],
            "saturated_2": ag["2"]["saturated_fraction"],
            "saturated_5": ag["5"]["saturated_fraction"],
            "rms_last_10s": rms, "final_error": final,
            "synchronized": bool(rms < SYNC and final < SYNC),
            "estimates_bounded": bool(m["estimates_bounded"])}


NUMBERS = [
    ("peak \\|τ_c\\|/τ_max, all agents", "peak_tau_c", "{:.3g}"),
    ("peak \\|τ_c\\|/τ_max, agent 2", "peak_tau_c_2", "{:.3g}"),
    ("peak \\|τ_c\\|/τ_max, agent 5", "peak_tau_c_5", "{:.3g}"),
    ("peak \\|τ\\| (all agents)", "peak_tau", "{:.3f}"),
    ("peak plant input of leader 2", "plant_input_2", "{:.3g}"),
    ("time fraction saturated, agent 2", "saturated_2", "{:.3f}"),
    ("time fraction saturated, agent 5", "saturated_5", "{:.3f}"),
    ("max RMS sync error, last 10 s", "rms_last_10s", "{:.2g}"),
    ("max final error to the unhedged reference", "final_error", "{:.2g}"),
]
CLAIMS = [
    ("synchronized (RMS and final error < 1e-2)", lambda r: r["synchronized"]),
    ("estimates bounded", lambda r: r["estimates_bounded"]),
    ("peak \\|τ_c\\| ≤ τ_max (the literal claim)", lambda r: r["peak_tau_c"] <= 1.0),
    ("peak \\|τ_c\\| ≤ 1.5 τ_max", lambda r: r["peak_tau_c"] <= 1.5),
    ("peak \\|τ_c\\| ≤ 2 τ_max", lambda r: r["peak_tau_c"] <= 2.0),
]


def spread(values: list[float], fmt: str) -> str:
    """``median [min – max]``."""
    return (f"{fmt.format(statistics.median(values))} "
            f"[{fmt.format(min(values))} – {fmt.format(max(values))}]")


def table(rows: list[dict], name: str, structures: list[str],
          settings: list[tuple[str, dict]]) -> str:
    """The markdown tables of one scenario: spreads and claims per structure, then the peak
    per integrator setting."""
    cols = {s: [r for r in rows if r["scenario"] == name and r["structure"] == s
                and "error" not in r] for s in structures}
    failed = sum(1 for r in rows if r["scenario"] == name and "error" in r)
    n = {s: len(c) for s, c in cols.items()}
    lines = ["| | " + " | ".join(f"{s} ({n[s]} runs)" for s in structures) + " |",
             "|---" * (len(structures) + 1) + "|"]
    for title, key, fmt in NUMBERS:
        lines.append(f"| {title} | " + " | ".join(
            spread([r[key] for r in cols[s]], fmt) if cols[s] else "–" for s in structures)
            + " |")
    for title, holds in CLAIMS:
        lines.append(f"| {title} | " + " | ".join(
            f"{sum(bool(holds(r)) for r in cols[s])} / {n[s]}" for s in structures) + " |")
    if failed:
        lines.append(f"\n{failed} member(s) failed (see --json).")
    lines += ["", "| integrator | " + " | ".join(f"{s}: peak τ_c/τ_max" for s in structures)
              + " |", "|---" * (len(structures) + 1) + "|"]
    for method, opts in settings:
        lab = label(method, opts)
        cells = []
        for s in structures:
            vals = [r["peak_tau_c"] for r in cols[s] if r["setting"] == lab]
            cells.append(spread(vals, "{:.3g}") if vals else "–")
        lines.append(f"| {lab} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    """Run the ensemble (all cores), print the tables, optionally write every run as JSON."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenarios", nargs="*", default=list(SCENARIOS))
    ap.add_argument("--structures", nargs="*", default=None,
                    help="estimate structures (default: every one the library implements)")
    ap.add_argument("--perturbations", type=int, default=4,
                    help="initial states per setting, the scenario's included (default 4)")
    ap.add_argument("--shipped-only", action="store_true",
                    help="only the shipped integrator (DOPRI5 rtol 1e-6, atol 1e-9)")
    ap.add_argument("--t-final", type=float, default=60.0)
    ap.add_argument("--generated", type=Path, default=None, metavar="DIR",
                    help="generated system folder (default: the scenario's system)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--json", type=Path, default=None, help="write every run here")
    args = ap.parse_args()
    if args.perturbations < 1:
        ap.error("--perturbations must be >= 1")
    settings = [SHIPPED] if args.shipped_only else SETTINGS
    jobs, order = [], {}
    for name in args.scenarios:
        structures = args.structures or list(load(name, generated=args.generated)
                                             .system.structures)
        order[name] = structures
        jobs += [(name, s, m, o, k, args.t_final, args.generated) for s in structures
                 for m, o in settings for k in range(args.perturbations)]
    from tqdm import tqdm

    with ProcessPoolExecutor(max_workers=max(1, args.workers)) as pool:
        rows = list(tqdm(pool.map(one_run, jobs), total=len(jobs), desc="ensemble",
                         file=sys.stderr, mininterval=2.0))
    for name in args.scenarios:
        print(f"\n### {name}, {args.t_final:g} s: {len(settings)} integrator setting(s) × "
              f"{args.perturbations} initial state(s)\n")
        print(table(rows, name, order[name], settings))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
