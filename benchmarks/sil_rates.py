"""The discrete-time flight loop (SIL) against the continuous-time runtime, per control rate:
RMS synchronization error over the metrics window, peak |tau_c| / tau_max and refused periods,
per agent, for the library's guarded step and the unguarded update (docs/embedded.md).

    .venv/bin/python benchmarks/sil_rates.py [--t-final 20] [--rates 100,1000,10000,100000]
"""

from __future__ import annotations

import argparse
import time

from elsync.runtime import flight, metrics
from elsync.runtime.errors import SimulationError
from elsync.runtime.scenario import load
from elsync.runtime.simulate import simulate


def _cells(m: dict) -> list[str]:
    return [f"{v['rms_error_window']:.4f} / {v['max_abs_tau_c']:.2f}"
            for _, v in sorted(m["agents"].items())]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenarios", default="paper_mu1,paper_mu100")
    ap.add_argument("--t-final", type=float, default=20.0)
    ap.add_argument("--rates", default="100,1000,10000,100000")
    args = ap.parse_args()
    for name in args.scenarios.split(","):
        base = load(name, {"output": {"t_final": args.t_final}})
        cont = metrics.metrics(simulate(base))
        ids = sorted(cont["agents"])
        print(f"\n{name}, {args.t_final:g} s: RMS sync error (window) / peak |tau_c| per agent")
        print("| run | refused | " + " | ".join(f"agent {a}" for a in ids) + " | wall s |")
        print("|---" * (len(ids) + 3) + "|")
        print("| continuous (DOPRI5) | - | " + " | ".join(_cells(cont)) + " | - |")
        for rate in (float(r) for r in args.rates.split(",")):
            for guard in (True, False):
                sc = load(name, {"output": {"t_final": args.t_final},
                                 "flight": {"rate_hz": rate}})
                t0 = time.perf_counter()
                label = f"{rate:g} Hz {'guarded' if guard else 'unguarded'}"
                try:
                    run = flight.simulate_flight(sc, flight.InProcess(sc.system, "double"),
                                                 guard=guard)
                except SimulationError as exc:
                    print(f"| {label} | diverged at t = {exc.t:.3g} s |" + " |" * len(ids)
                          + f" {time.perf_counter() - t0:.1f} |")
                    continue
                refused = sum(sum(d.values()) for d in run.refusals.values())
                share = refused / (run.periods * len(ids))
                print(f"| {label} | {share:.0%} | " + " | ".join(_cells(metrics.metrics(
                    run.result))) + f" | {time.perf_counter() - t0:.1f} |", flush=True)


if __name__ == "__main__":
    main()
