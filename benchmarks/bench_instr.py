"""Instructions of a whole run against the instructions of its generated kernels (issue 24).

    .venv/bin/python benchmarks/bench_instr.py [--scenario paper_mu1] [--t-final 10]

Runs the bare C driver (``runtime/csrc/bench_main.c``: one ``els_run`` over the horizon, no
Python) under ``valgrind --tool=callgrind`` and reads, from ``callgrind_annotate --inclusive``,
the x86-64 instructions of ``els_run`` (the run) and of every generated kernel entry point
(``<sys>_kernel_*``: the CasADi code, the floor no runtime can go under for the same
evaluations). It prints both, their ratio (goal <= 1.3), the evaluations, the accepted and
rejected steps, and the share of each other function in the run. Instruction counts do not
depend on the machine's load, so one run is enough (the figures are deterministic).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

GOAL = 1.3
# valgrind does not decode AVX-512, which -march=native selects on recent x86 hosts: the counted
# build is the runtime's own flags with the ISA pinned to x86-64-v3 (AVX2, no FMA contraction).
FLAGS = "-O3 -march=x86-64-v3 -ffp-contract=off"


def annotate(out: Path, inclusive: bool = True) -> dict[str, int]:
    """Function name -> instructions, inclusive of its callees or its own
    (``callgrind_annotate [--inclusive=yes]``)."""
    cmd = ["callgrind_annotate", "--threshold=100", str(out)]
    text = subprocess.run(cmd + (["--inclusive=yes"] if inclusive else []), capture_output=True,
                          text=True, check=True).stdout
    cost: dict[str, int] = {}
    for line in text.splitlines():
        m = re.match(r"\s*([\d,]+)\s+\([^)]*\)\s+\S*:(\S+)", line) or \
            re.match(r"\s*([\d,]+)\s+\S*:(\S+)", line)
        if m:
            name = m.group(2).split("'")[0]
            cost[name] = max(cost.get(name, 0), int(m.group(1).replace(",", "")))
    return cost


def measure(scenario: str, t_final: float) -> dict[str, float]:
    """Run the scenario's bare C loop under callgrind; the figures as a dict."""
    import numpy as np

    os.environ.setdefault("ELSYNC_RUNTIME_CFLAGS", FLAGS)

    from elsync.runtime import native
    from elsync.runtime.build import bench_executable
    from elsync.runtime.scenario import load
    from elsync.runtime.simulate import config, initial_state, simulate

    sc = load(scenario, {"output": {"t_final": t_final}})
    res = simulate(sc)
    exe = bench_executable(sc.system.name)
    K = int(round(sc.t_final / sc.dt_out)) + 1
    t_s = np.arange(K) * sc.dt_out
    with tempfile.TemporaryDirectory() as d:
        dump, out = Path(d) / "net.bin", Path(d) / "cg.out"
        with dump.open("wb") as f:
            native.write_dump({**config(sc), "max_steps": 100_000_000}, [t_s, initial_state(sc)],
                              f)
        subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}",
                        "--toggle-collect=els_run", str(exe), str(dump)],
                       capture_output=True, text=True, check=True)
        incl, own = annotate(out), annotate(out, inclusive=False)
    prefix = f"{sc.system.name}_kernel_"
    kernels = sum(v for k, v in incl.items() if k.startswith(prefix))
    run = incl.get("els_run", 0)
    if run == 0 or kernels == 0:
        raise SystemExit("bench_instr: callgrind did not report els_run or the kernels")
    shares = {k: v / run for k, v in own.items() if not k.startswith(prefix) and v > run / 200}
    return {"run": run, "kernels": kernels, "ratio": run / kernels,
            "rhs": res.stats["rhs"], "accepted": res.stats["accepted"],
            "rejected": res.stats["rejected"], **{f"self:{k}": v for k, v in shares.items()}}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default="paper_mu1")
    ap.add_argument("--t-final", type=float, default=10.0, help="simulated seconds (default 10)")
    args = ap.parse_args(argv)
    if shutil.which("valgrind") is None or shutil.which("callgrind_annotate") is None:
        print("bench_instr: valgrind is not installed (.ci/apt/embedded.txt)", file=sys.stderr)
        return 2
    m = measure(args.scenario, args.t_final)
    ev = m["rhs"]
    print(f"{args.scenario}, {args.t_final:g} s: {int(ev)} network evaluations, "
          f"{int(m['accepted'])} accepted steps, {int(m['rejected'])} rejected "
          f"({100 * m['rejected'] / (m['accepted'] + m['rejected']):.1f} %)")
    print(f"C flags: {os.environ.get('ELSYNC_RUNTIME_CFLAGS')}")
    print(f"run (els_run):     {m['run'] / 1e6:10.1f} M instructions   {m['run'] / ev:7.0f} / eval")
    print(f"kernels (CasADi):  {m['kernels'] / 1e6:10.1f} M instructions   "
          f"{m['kernels'] / ev:7.0f} / eval")
    print(f"run / kernels:     {m['ratio']:10.3f}     (goal <= {GOAL})")
    for k, v in sorted(((k, v) for k, v in m.items() if k.startswith("self:")),
                       key=lambda kv: -kv[1]):
        print(f"  self {k[5:]:45s} {100 * v:5.1f} %")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
