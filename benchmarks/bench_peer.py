"""elsync against a JIT peer and a SciPy implementation of the same closed loop (issue 24).

    .venv/bin/python benchmarks/bench_peer.py [--rounds 5] [--scipy-horizon 3]

For the paper scenarios (mu = 1 and mu = 100, the paper's full structure, 60 s):
1. the numba peer (``benchmarks/peer_numba.py``, written from the equation spec) is compiled
   (its JIT time printed apart) and its trajectory checked against the runtime's over the
   whole horizon before anything is timed (largest difference relative to each column's scale
   <= 1e-2; else the benchmark stops: a wrong peer is no yardstick);
2. elsync (``runtime.simulate``: Python driving the C runtime) and the peer are timed in
   interleaved rounds; each figure is the fastest of its rounds (the minimum filters out the
   neighbours' bursts), the ratio is peer / elsync;
3. the SciPy implementation (``runtime/oracle.py``: ``solve_ivp`` RK45, the same tolerances)
   against elsync on a shorter horizon (``--scipy-horizon`` s; the SciPy run of 60 s takes
   minutes), interleaved the same way.
The load average and the commit are printed with the figures. Goals: peer / elsync >= 5,
SciPy / elsync >= 500.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

# Two DOPRI5 codes with the same step control agree to ~1e-5 until they cross a saturation
# kink on different steps (mu = 100: a steep mu-modification) and then differ up to ~2e-3 in an
# estimate for a while; a wrong law differs at O(1).
GOAL_PEER, GOAL_SCIPY, AGREE = 5.0, 500.0, 1e-2


def context() -> str:
    """Commit, load average and CPU count: printed with every figure."""
    try:
        rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                             capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        rev = "unknown"
    la = os.getloadavg()
    return f"commit {rev}, load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}, " \
           f"{os.cpu_count()} CPUs"


def agreement(Y: np.ndarray, ref: np.ndarray) -> float:
    """Largest |Y - ref| relative to each column's scale max(1, max |ref|)."""
    scale = np.maximum(1.0, np.abs(ref).max(axis=0))
    return float((np.abs(Y - ref) / scale).max())


def interleaved(fns: dict, rounds: int) -> dict[str, float]:
    """Fastest wall time (s) of each callable over ``rounds`` interleaved rounds."""
    best = {k: float("inf") for k in fns}
    for _ in range(rounds):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            best[k] = min(best[k], time.perf_counter() - t0)
    return best


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--scipy-horizon", type=float, default=2.0,
                    help="seconds simulated for the SciPy comparison (0: skip)")
    ap.add_argument("--scenarios", nargs="*", default=["paper_mu1", "paper_mu100"])
    args = ap.parse_args(argv)
    try:
        from benchmarks.peer_numba import Peer
    except ImportError as e:
        print(f"bench_peer: the numba peer needs numba ({e})", file=sys.stderr)
        return 2
    from elsync.runtime.oracle import simulate_oracle
    from elsync.runtime.scenario import load
    from elsync.runtime.simulate import simulate

    print(context())
    for name in args.scenarios:
        sc = load(name)
        res = simulate(sc)
        peer = Peer(sc)
        t0 = time.perf_counter()
        _, Y, pst = peer.run()  # first call: JIT compilation + one run
        jit = time.perf_counter() - t0
        dev = agreement(Y, res.y)
        print(f"{name} 60 s: peer agrees with elsync to {dev:.2e} (relative; limit {AGREE:g}); "
              f"steps elsync {res.stats['accepted']}/{res.stats['rejected']} rejected, "
              f"peer {pst['accepted']}/{pst['rejected']}; peer JIT + first run {jit:.1f} s")
        if not dev <= AGREE:
            print(f"bench_peer: the peer's trajectory differs from elsync's by {dev:.3g}: not "
                  "timed", file=sys.stderr)
            return 1
        b = interleaved({"elsync": lambda sc=sc: simulate(sc), "peer": peer.run}, args.rounds)
        r = b["peer"] / b["elsync"]
        print(f"  elsync {b['elsync']:.3f} s, numba peer {b['peer']:.3f} s (fastest of "
              f"{args.rounds}, interleaved): peer / elsync = {r:.2f}x   (goal >= {GOAL_PEER:g}x)")
        if args.scipy_horizon > 0:
            short = load(name, {"output": {"t_final": args.scipy_horizon}})
            rounds = max(1, min(2, args.rounds))
            b = interleaved({"elsync": lambda s=short: simulate(s),
                             "scipy": lambda s=short: simulate_oracle(s)}, rounds)
            r = b["scipy"] / b["elsync"]
            print(f"  over {args.scipy_horizon:g} s: elsync {b['elsync']:.4f} s, SciPy "
                  f"{b['scipy']:.2f} s (fastest of {rounds}): SciPy / elsync = {r:.0f}x   "
                  f"(goal >= {GOAL_SCIPY:g}x)")
    print(context())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
