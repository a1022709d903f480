"""Simulation benchmark (``make bench-sim``): wall times, not a test.

1. The paper scenario (paper_mu1, 60 s) through the runtime (Python driving C in 1 s chunks)
   for every estimate structure the library implements (full: the paper's, more adapted
   parameters; masked: Remark 7), and through the NumPy/SciPy oracle (SciPy RK45 = the same
   Dormand-Prince 5(4) tableau, the same tolerances); their ratio.
2. The same network replicated to 7, 70 and 700 agents (runtime.synthetic.paper_like), 60 s.
3. The runtime's overhead over a bare C loop (csrc/bench_main.c: one els_run call, no Python).
Goals on the 2-core machine: paper 60 s <= 0.2 s; 700 agents x 60 s <= 40 s; overhead <= 1.2x.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from elsync.runtime import native
from elsync.runtime.build import bench_executable
from elsync.runtime.oracle import simulate_oracle
from elsync.runtime.scenario import Scenario, load
from elsync.runtime.simulate import config, initial_state, simulate
from elsync.runtime.synthetic import paper_like

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from benchmarks.bench_peer import context  # noqa: E402


def best(fn, repeat: int) -> tuple[float, object]:
    """Smallest wall time (s) of ``repeat`` calls and the last result."""
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def _cpu(fn) -> float:
    """CPU seconds of one call (less sensitive than wall time to other jobs on the machine)."""
    t0 = time.process_time()
    fn()
    return time.process_time() - t0


def bare_c(sc: Scenario, repeat: int) -> float:
    """Wall time (s, best of ``repeat``) of the bare C loop over the whole horizon."""
    exe = bench_executable(sc.system.name)
    K = int(round(sc.t_final / sc.dt_out)) + 1
    t_s = np.arange(K) * sc.dt_out
    with tempfile.TemporaryDirectory() as d:
        dump = Path(d) / "net.bin"
        with dump.open("wb") as f:  # the same els_config as the runtime's (csrc/config.def)
            native.write_dump({**config(sc), "max_steps": 100_000_000}, [t_s, initial_state(sc)],
                              f)
        walls = []
        for _ in range(repeat):
            out = subprocess.run([str(exe), str(dump)], capture_output=True, text=True,
                                 check=True).stdout.split()
            walls.append(float(out[0]))
    return min(walls)


def main() -> None:
    """Run the benchmark and print a table."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--oracle-horizon", type=float, default=60.0,  # ~2-3 min
                    help="seconds simulated by the NumPy oracle (wall scaled to 60 s; 0: skip)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--agents", type=int, nargs="*", default=[7, 70, 700],
                    help="network sizes of part 2")
    args = ap.parse_args()
    print(context())
    sc = load("paper_mu1")
    simulate(sc)  # build + warm-up
    w_rt, res = best(lambda: simulate(sc), args.repeat)
    print(f"integrator: {res.integrator}")
    for structure in sc.system.structures:
        s2 = load("paper_mu1", {"estimates": {"structure": structure}})
        w, r = best(lambda s2=s2: simulate(s2), args.repeat)
        cpu = min(_cpu(lambda s2=s2: simulate(s2)) for _ in range(args.repeat))
        goal = "   (goal <= 0.2 s)" if structure == "full" else ""
        print(f"paper_mu1 60 s, {structure:6s} structure, runtime: {w:8.3f} s wall, "
              f"{cpu:.3f} s CPU   {r.stats['accepted']} steps, {r.stats['rejected']} rejected, "
              f"{r.stats['rhs']} evaluations{goal}")
    print(f"paper_mu1 60 s, default ({sc.structure}), runtime:  {w_rt:8.3f} s")
    if args.oracle_horizon > 0:  # 0: skip the (slow) oracle
        osc = load("paper_mu1", {"output": {"t_final": args.oracle_horizon}})
        _, _, w_or, _ = simulate_oracle(osc)
        w_or60 = w_or * 60.0 / args.oracle_horizon
        note = "" if args.oracle_horizon == 60.0 else f" (measured over {args.oracle_horizon:g} s)"
        print(f"paper_mu1 60 s, NumPy/SciPy oracle:        {w_or60:8.3f} s{note}")
        print(f"speed-up runtime / oracle:                 {w_or60 / w_rt:8.1f} x")
    w_bare = bare_c(sc, args.repeat)
    print(f"paper_mu1 60 s, bare C loop:               {w_bare:8.3f} s")
    print(f"runtime overhead over bare C:              {w_rt / w_bare:8.3f} x   (goal <= 1.2x)")
    for n in args.agents:
        scn = paper_like(n)
        rep = args.repeat if n < 700 else 1
        w, r = best(lambda scn=scn: simulate(scn), rep)
        extra = ""
        if n == 70:
            extra = f"   bare C {bare_c(scn, 1):.3f} s"
        goal = "   (goal <= 40 s)" if n == 700 else ""
        print(f"{n:4d} agents x 60 s, runtime:               {w:8.3f} s   "
              f"{r.stats['accepted']} steps{extra}{goal}")
    print(context())


if __name__ == "__main__":
    main()
