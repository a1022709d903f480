"""CPU per agent-evaluation against the network size, and a 10^4-agent run in bounded memory.

    .venv/bin/python benchmarks/bench_scale.py [--agents 7 70 700 7000 10000] [--rounds 5]
    .venv/bin/python benchmarks/bench_scale.py --full 10000 [--t-final 60]

Part 1: for each size N, the paper network replicated (``runtime.synthetic.paper_like``)
through the bare C loop (``runtime/csrc/bench_main.c``: one ``els_run``, no Python), over a
horizon that makes each run about a second; the sizes run in interleaved rounds, each figure
the fastest of its rounds, and every size is printed as ns per agent-evaluation (wall /
(network evaluations x N)) and as a ratio to the smallest size measured in the same rounds
(goal at 10^4 agents: <= 1.2). Part 2 (``--full N``): ``runtime.stream`` of N agents
over ``--t-final`` seconds in a child process: wall and CPU time, the child's peak resident
memory, the store's size on disk. Load average and commit are printed with the figures;
``--plot PNG`` draws part 1 (``make bench-scale`` writes out/bench/scale.png).
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks.bench_peer import context  # noqa: E402

GOAL = 1.2
EVALS_PER_RUN = 3e7  # agent-evaluations per timed run (~1-4 s)


def horizon(n: int) -> float:
    """Simulated seconds for about EVALS_PER_RUN agent-evaluations (~6 000 evaluations/s)."""
    return float(min(60.0, max(0.02, round(EVALS_PER_RUN / (6000.0 * n), 2))))


def dumps(sizes: list[int], folder: Path) -> dict[int, tuple[Path, Path, int]]:
    """Per size: (executable, network dump, network evaluations of the run)."""
    from elsync.runtime import native
    from elsync.runtime.build import bench_executable
    from elsync.runtime.simulate import config, initial_state, simulate
    from elsync.runtime.synthetic import paper_like

    out = {}
    for n in sizes:
        sc = paper_like(n, t_final=horizon(n))
        evals = simulate(sc).stats["rhs"]  # the runtime's count for the same run
        K = int(round(sc.t_final / sc.dt_out)) + 1
        dump = folder / f"net{n}.bin"
        with dump.open("wb") as f:
            native.write_dump({**config(sc), "max_steps": 100_000_000},
                              [np.arange(K) * sc.dt_out, initial_state(sc)], f)
        out[n] = (bench_executable(sc.system.name), dump, evals)
    return out


def plot(ns: dict[int, float], path: Path) -> None:
    """ns per agent-evaluation against N (log scale), with the goal band (<= 1.2x of the
    smallest N) shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sizes = sorted(ns)
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.axhspan(0, GOAL * ns[sizes[0]], color="0.92", label=f"<= {GOAL:g}x of N = {sizes[0]}")
    ax.plot(sizes, [ns[n] for n in sizes], "o-", color="C0", label="elsync, bare C loop")
    ax.set_xscale("log")
    ax.set_xlabel("agents N")
    ax.set_ylabel("ns per agent-evaluation")
    ax.set_ylim(0, 1.5 * max(ns.values()))
    ax.legend(loc="upper left", frameon=False)
    ax.set_title(context(), fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def part1(sizes: list[int], rounds: int, figure: Path | None = None) -> None:
    with tempfile.TemporaryDirectory() as d:
        runs = dumps(sizes, Path(d))
        best = {n: float("inf") for n in sizes}
        for _ in range(rounds):
            for n, (exe, dump, _) in runs.items():
                out = subprocess.run([str(exe), str(dump)], capture_output=True, text=True,
                                     check=True).stdout.split()
                best[n] = min(best[n], float(out[0]))
    base = sizes[0]
    ns = {n: 1e9 * best[n] / (runs[n][2] * n) for n in sizes}
    print(f"bare C loop, fastest of {rounds} interleaved rounds:")
    for n in sizes:
        goal = f"   (goal <= {GOAL:g} at 10^4)" if n >= 10_000 else ""
        print(f"  N = {n:6d}: {horizon(n):5.2f} s simulated, {runs[n][2]:7d} evaluations, "
              f"{ns[n]:6.0f} ns per agent-evaluation, {ns[n] / ns[base]:5.2f}x N = {base}{goal}")
    if figure is not None:
        plot(ns, figure)
        print(f"figure: {figure}")


def part2(n: int, t_final: float, output: dict) -> None:
    """Stream N agents over t_final seconds in a child process; wall, CPU, peak RSS, disk."""
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "run"
        code = ("import sys; from elsync.runtime.synthetic import paper_like; "
                "from elsync.runtime.stream import stream; "
                f"stream(paper_like({n}, t_final={t_final}, output={output!r}), sys.argv[1], "
                "progress=True)")
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", code, str(out)], check=True)
        wall = time.perf_counter() - t0
        ru = resource.getrusage(resource.RUSAGE_CHILDREN)
        size = sum(f.stat().st_size for f in out.rglob("*") if f.is_file())
    cpu = ru.ru_utime + ru.ru_stime
    print(f"N = {n}, {t_final:g} s streamed ({output}): {wall:.1f} s wall, {cpu:.1f} s CPU, "
          f"peak RSS {ru.ru_maxrss / 1024:.0f} MB, store {size / 2**20:.0f} MB on disk")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--agents", type=int, nargs="*", default=[7, 70, 700, 7000, 10000])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--full", type=int, default=0, metavar="N",
                    help="stream N agents over --t-final seconds instead (peak memory)")
    ap.add_argument("--plot", type=Path, default=None, metavar="PNG",
                    help="also draw ns per agent-evaluation against N into PNG")
    ap.add_argument("--t-final", type=float, default=60.0)
    ap.add_argument("--dt", type=float, default=0.05, help="--full: output step (s)")
    ap.add_argument("--estimates-every", type=int, default=20,
                    help="--full: the whole state every k-th sample")
    args = ap.parse_args(argv)
    print(context())
    if args.full:
        part2(args.full, args.t_final,
              {"dt": args.dt, "estimates_every": args.estimates_every})
    else:
        part1(sorted(args.agents), args.rounds, args.plot)
    print(context())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
