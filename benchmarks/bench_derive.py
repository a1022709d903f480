"""Benchmark of the derivation (run by ``make bench-derive``).

Prints, on this machine:
1. per system, the cold wall time (fresh process, imports included) of derive + all proofs
   (no code generation), against the goal of 10 s for the spacecraft;
2. for n-link planar arms, n = 1..6, the time of M, C, G and of M, C, G + their regressors,
   against the goal of 2 s for the 4-link arm (M, C, G + regressor).
Figures are wall-clock seconds, best of ``--repeat`` runs with SymPy's cache cleared before each.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time

from sympy.core.cache import clear_cache

from derive import systems
from derive.lagrange import dynamics
from derive.model import SystemSpec
from derive.regressor import try_factorize
from derive.systems._planar_arm import planar_arm

COLD = (
    "import time; t = time.perf_counter(); "
    "from derive import systems; from derive.derivation import derive; "
    "derive(systems.load({name!r})); print(time.perf_counter() - t)"
)


def cold_derive(name: str) -> tuple[float, float]:
    """(wall seconds of the whole process, seconds inside derive incl. imports)."""
    t = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-c", COLD.format(name=name)], check=True, capture_output=True, text=True
    )
    return time.perf_counter() - t, float(out.stdout.strip())


def arm(n: int, repeat: int) -> tuple[float, float]:
    """Best (M, C, G) and (M, C, G + regressors) seconds for an n-link arm."""
    fields = planar_arm(n)
    spec = SystemSpec(
        f"arm{n}",
        "bench",
        "lagrangian",
        fields["q"],
        fields["qd"],
        fields["parameters"],
        fields["lagrangian"],
        fields["nominal"],
    )
    best_dyn, best_all = float("inf"), float("inf")
    for _ in range(repeat):
        clear_cache()  # SymPy memoizes: without this, repeats would time cache hits
        t = time.perf_counter()
        dyn = dynamics(spec)
        t_dyn = time.perf_counter() - t
        for name in ("M", "C", "G"):
            try_factorize(name, getattr(dyn, name), spec.parameters)
        best_dyn = min(best_dyn, t_dyn)
        best_all = min(best_all, time.perf_counter() - t)
    return best_dyn, best_all


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--skip-mrp", action="store_true", help="leave out spacecraft_mrp (~1-2 min)")
    args = p.parse_args()
    print("derive + all proofs, cold process (s)")
    print(f"  {'system':<16} {'process':>8} {'derive':>8}  goal")
    for name in systems.names():
        if args.skip_mrp and name == "spacecraft_mrp":
            continue
        wall, inside = cold_derive(name)
        goal = "  <= 10 s: " + ("met" if wall <= 10 else "MISSED") if name == "spacecraft" else ""
        print(f"  {name:<16} {wall:8.2f} {inside:8.2f}{goal}", flush=True)
    print(f"\nn-link planar arm (s, best of {args.repeat})")
    print(f"  {'n':>2} {'M,C,G':>8} {'+regressor':>11} {'ratio':>6}  goal")
    for n in range(1, 7):
        t_dyn, t_all = arm(n, args.repeat)
        goal = "  <= 2 s: " + ("met" if t_all <= 2 else "MISSED") if n == 4 else ""
        print(f"  {n:>2} {t_dyn:8.3f} {t_all:11.3f} {t_all / t_dyn:6.2f}{goal}", flush=True)


if __name__ == "__main__":
    main()
