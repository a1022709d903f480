"""Integrator ensemble for the paper's mu = 100 claim (``make ensemble``; docs/runtime.md).

For each estimate structure the library implements, paper_mu100 (60 s) is run with 9
integrator settings (DOPRI5 at 6 tolerances, RK4 at 3 fixed steps). Printed per run: the peak
|tau_c| / tau_max over all agents (and of agents 2 and 5), the time fraction leader 2 is
saturated, the largest RMS synchronization error over the last 10 s; then, per structure, how
often the claim "commanded inputs stay within the limit" holds within 1.5x and 2x tau_max.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from runtime.metrics import metrics
from runtime.scenario import load
from runtime.simulate import simulate

SETTINGS = [("dopri5", {"rtol": r, "atol": r * 1e-3}) for r in
            (1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10)] + \
           [("rk4", {"dt": dt}) for dt in (1e-4, 5e-5, 2e-5)]
SYNC = 1e-2  # the synchronization threshold of tests/test_scenario_paper.py


def label(method: str, opts: dict) -> str:
    """Human-readable setting: rtol with atol, or the fixed step."""
    if method == "rk4":
        return f"RK4 dt = {opts['dt']:g} s"
    return f"DOPRI5 rtol {opts['rtol']:g}, atol {opts['atol']:g}"


def side_by_side(generated: Path | None = None) -> None:
    """paper_mu1 / paper_mu100 with the shipped integrator, one column per (mu, structure)."""
    cols = []
    for name in ("paper_mu1", "paper_mu100"):
        base = load(name, generated=generated)
        for structure in base.system.structures:
            sc = load(name, {"estimates": {"structure": structure}}, generated=generated)
            cols.append((f"μ = {sc.mu:g}, {structure}", sc, metrics(simulate(sc))))
    rows = [
        ("peak \\|τ_c\\|/τ_max, all agents", lambda sc, m: max(
            a["max_abs_tau_c"] for a in m["agents"].values()) / sc.tau_max.max(), "{:.3g}"),
        ("peak \\|τ_c\\| agent 2 / agent 5 (N m)", lambda sc, m: (
            m["agents"]["2"]["max_abs_tau_c"], m["agents"]["5"]["max_abs_tau_c"]),
         "{:.3g} / {:.3g}"),
        ("peak \\|τ\\| (all agents)", lambda sc, m: max(
            a["max_abs_tau"] for a in m["agents"].values()), "{:.3f}"),
        ("peak plant input of leader 2", lambda sc, m: m["agents"]["2"]["max_abs_plant_input"],
         "{:.3g}"),
        ("time fraction saturated, agent 2 / 5", lambda sc, m: (
            m["agents"]["2"]["saturated_fraction"], m["agents"]["5"]["saturated_fraction"]),
         "{:.3f} / {:.3f}"),
        ("max RMS sync error, last 10 s", lambda sc, m: max(
            a["rms_error_last_10s"] for a in m["agents"].values()), "{:.2g}"),
        ("max final error to the unhedged reference", lambda sc, m: max(
            a["final_error_to_reference"] for a in m["agents"].values()), "{:.2g}"),
        ("estimates bounded", lambda sc, m: m["estimates_bounded"], "{}"),
    ]
    print("| | " + " | ".join(c[0] for c in cols) + " |")
    print("|---" * (len(cols) + 1) + "|")
    for label_, f, fmt in rows:
        vals = []
        for _, sc, m in cols:
            v = f(sc, m)
            vals.append(fmt.format(*v) if isinstance(v, tuple) else fmt.format(v))
        print(f"| {label_} | " + " | ".join(vals) + " |")


def main() -> None:
    """Run the ensemble and print one markdown table per structure plus a summary."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default="paper_mu100")
    ap.add_argument("--t-final", type=float, default=60.0)
    ap.add_argument("--generated", type=Path, default=None, metavar="DIR",
                    help="generated system folder (default: the scenario's system)")
    ap.add_argument("--structures", nargs="*", default=None,
                    help="structures to run (default: every one the library implements)")
    ap.add_argument("--side-by-side", action="store_true",
                    help="only the paper scenarios per structure, shipped integrator")
    args = ap.parse_args()
    if args.side_by_side:
        side_by_side(args.generated)
        return
    base = load(args.scenario, generated=args.generated)
    summary = []
    for structure in args.structures or base.system.structures:
        print(f"\n### structure = {structure} ({args.scenario}, {args.t_final:g} s)\n")
        print("| integrator | peak τ_c/τ_max (all) | agent 2 | agent 5 | sat. agent 2 | "
              "max RMS last 10 s | wall s |")
        print("|---|---|---|---|---|---|---|")
        peaks = []
        for method, opts in SETTINGS:
            sc = load(args.scenario, {"integrator": {"method": method, **opts},
                                      "estimates": {"structure": structure},
                                      "output": {"t_final": args.t_final}},
                      generated=args.generated)
            t0 = time.perf_counter()
            try:
                m = metrics(simulate(sc))
            except Exception as exc:  # noqa: BLE001 - report a failed setting as a row
                print(f"| {label(method, opts)} | failed: {exc} | | | | | |")
                peaks.append(float("inf"))
                continue
            wall = time.perf_counter() - t0
            tm = float(sc.tau_max.max())
            ag = m["agents"]
            pk = max(a["max_abs_tau_c"] for a in ag.values()) / tm
            rms = max(a["rms_error_last_10s"] for a in ag.values())
            peaks.append(pk)
            print(f"| {label(method, opts)} | {pk:.3g} | {ag['2']['max_abs_tau_c'] / tm:.3g} | "
                  f"{ag['5']['max_abs_tau_c'] / tm:.3g} | {ag['2']['saturated_fraction']:.3f} | "
                  f"{rms:.2g}{'' if rms < SYNC else ' (not synchronized)'} | {wall:.2f} |",
                  flush=True)
        k15 = sum(p <= 1.5 for p in peaks)
        k2 = sum(p <= 2.0 for p in peaks)
        summary.append(f"| {structure} | {len(peaks)} | {k15} / {len(peaks)} | "
                       f"{k2} / {len(peaks)} | {min(peaks):.3g} – {max(peaks):.3g} |")
    print("\n| structure | settings | claim holds within 1.5 τ_max | within 2 τ_max | "
          "peak τ_c/τ_max range |")
    print("|---|---|---|---|---|")
    print("\n".join(summary))


if __name__ == "__main__":
    main()
