"""``leader_step`` against the code the issue-8 goal was measured on, on this machine, now.

    .venv/bin/python benchmarks/bench_step.py [--rounds 5] [--baseline REV]

Issue 8 states leader_step took 127 ns before the libm-free step bound (commit ``5eff271``, the
parent of the commit that introduced it) and sets the goal <= 150 ns. Nanoseconds on this shared
VM drift by tens of percent within minutes, so a figure from another day is no yardstick. This
benchmark builds both libraries from git (the baseline's committed ``generated/spacecraft`` via
``git show REV:...``, and this checkout's ``generated/spacecraft``), drives both ``leader_step``
with the same inputs (the paper's gains, full structure, dt = 1e-7 s, estimates from zero as
in ``bench_c.py``), and times them in interleaved rounds: each round runs each program once,
each program reports the fastest of 400 blocks of 1000 calls (the minimum filters out the
neighbours' bursts). It prints ns per call per round, the best of each, their ratio, and the
goal expressed as the same ratio (150 / 127 = 1.18). ``--ir`` adds x86-64 instructions per
call under callgrind for both (load-independent); ``--also 6bbd465`` times a further old
revision with the baseline's API (6bbd465 introduced the libm-free bound; the issue measured it
at 423 ns, 3.3x the baseline).

The baseline's API has no mask argument (estimate structures came later); its program calls it
as it was. gcc -O2 -ffp-contract=off for both.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BASELINE = "5eff271"  # leader_step measured 127 ns in issue 8: before the libm-free step bound
GOAL_NS, BASELINE_NS = 150.0, 127.0
FILES = ("spacecraft.c", "spacecraft.h", "spacecraft_kernels.c", "spacecraft_kernels.h")

PROGRAM = r"""
#include <stdio.h>
#include <time.h>
#include "spacecraft.h"
#ifdef BENCH_IR
#include <valgrind/callgrind.h>
#endif
static volatile spacecraft_real sink;
static double now(void) {
  struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec * 1e9 + t.tv_nsec;
}
int main(void) {
  spacecraft_gains_t g = {50, 10, 10, 10, {0}};
  spacecraft_limits_t lim;
  spacecraft_state_t x;
  spacecraft_leader_t est = {0};
  spacecraft_output_t o;
  spacecraft_real r[SPACECRAFT_NQ] = {0};
  long i, n = %(calls)d;
  int k, block;
  double best = 1e30;
%(mask_decl)s
  for (k = 0; k < SPACECRAFT_NQ; ++k) {
    g.%(lambda_member)s[k] = 1; lim.tau_max[k] = 1; lim.delta[k] = 0.1;
    x.q[k] = 0.1; x.qd[k] = 0.1;
  }
  lim.mu = 1; lim.m_min = 0.01;
%(mask_init)s
#ifdef BENCH_IR
  CALLGRIND_ZERO_STATS;
#endif
  for (block = 0; block < %(blocks)d; ++block) {
    double t0 = now(), t;
    for (i = 0; i < n; ++i) {
      spacecraft_leader_step(&x, r, &g, &lim, %(mask_arg)s1e-7, &est, &o);
      sink = o.tau[0];
    }
    t = (now() - t0) / n;
    if (t < best) best = t;
  }
#ifdef BENCH_IR
  CALLGRIND_DUMP_STATS_AT("leader_step");
#endif
  printf("%%.1f %%.17g\n", best, (double)o.dt_max);
  return 0;
}
"""


def _program(masked_api: bool, calls: int, blocks: int) -> str:
    return PROGRAM % {
        "calls": calls, "blocks": blocks,
        "mask_decl": "  spacecraft_leader_mask_t mask;" if masked_api else "",
        "mask_init": ("  spacecraft_leader_mask_init(SPACECRAFT_STRUCTURE_FULL, &mask);"
                      if masked_api else ""),
        "mask_arg": "&mask, " if masked_api else "",
        # the baseline's API spells the member lambda (one name per quantity came later)
        "lambda_member": "Lambda" if masked_api else "lambda"}


def _sources(rev: str | None, folder: Path) -> None:
    """generated/spacecraft's library sources of ``rev`` (None: this checkout) into folder."""
    folder.mkdir(parents=True)
    for name in FILES:
        if rev is None:
            shutil.copy(ROOT / "generated" / "spacecraft" / name, folder / name)
        else:
            text = subprocess.run(["git", "-C", str(ROOT), "show",
                                   f"{rev}:generated/spacecraft/{name}"], check=True,
                                  capture_output=True, text=True).stdout
            (folder / name).write_text(text)


def _build(folder: Path, masked_api: bool, calls: int, blocks: int, ir: bool) -> Path:
    (folder / "bench.c").write_text(_program(masked_api, calls, blocks))
    exe = folder / ("bench_ir" if ir else "bench")
    subprocess.run(["gcc", "-std=gnu99", "-O2", "-ffp-contract=off",
                    *(["-DBENCH_IR"] if ir else []), "-I", str(folder), str(folder / "bench.c"),
                    str(folder / "spacecraft.c"), str(folder / "spacecraft_kernels.c"), "-lm",
                    "-o", str(exe)], check=True)
    return exe


def _ir(exe: Path, calls: int) -> float:
    out = exe.parent / "cg"
    subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}.%p", str(exe)],
                   check=True, capture_output=True)
    for dump in sorted(exe.parent.glob("cg.*")):
        text = dump.read_text()
        total = re.search(r"^(?:totals|summary): (\d+)", text, re.M)
        if re.search(r"^desc: Trigger: Client Request: leader_step", text, re.M) and total:
            return int(total.group(1)) / calls
    raise RuntimeError("no callgrind dump of the leader_step loop")


def main(argv: list[str] | None = None) -> int:
    """Command line."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=5, help="interleaved rounds (default 5)")
    ap.add_argument("--baseline", default=BASELINE,
                    help=f"git revision of the baseline (default {BASELINE})")
    ap.add_argument("--also", action="append", default=[], metavar="REV",
                    help="also time this older revision (same API as the baseline: no mask "
                         "argument), e.g. 6bbd465, the libm-free bound the issue measured at 423 "
                         "ns; repeatable")
    ap.add_argument("--ir", action="store_true", help="also instructions per call (callgrind)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        try:
            _sources(args.baseline, Path(tmp) / "base")
        except subprocess.CalledProcessError as exc:
            print(f"bench_step: baseline {args.baseline} not available from git "
                  f"({exc.stderr.strip()}); needs a clone with history", file=sys.stderr)
            return 2
        _sources(None, Path(tmp) / "now")
        exes = {"baseline": _build(Path(tmp) / "base", False, 1000, 400, False),
                "this tree": _build(Path(tmp) / "now", True, 1000, 400, False)}
        for rev in args.also:
            _sources(rev, Path(tmp) / rev)
            exes[rev] = _build(Path(tmp) / rev, False, 1000, 400, False)
        best = {k: float("inf") for k in exes}
        print(f"leader_step, ns per call (fastest of 400 x 1000 calls), baseline {args.baseline}")
        extra = "".join(f" {rev:>10} {'ratio':>7}" for rev in args.also)
        print(f"{'round':>5} {'baseline':>10} {'this tree':>10} {'ratio':>7}{extra}")

        def row(label: str, t: dict[str, float]) -> str:
            more = "".join(f" {t[rev]:10.1f} {t[rev] / t['baseline']:7.3f}" for rev in args.also)
            return (f"{label:>5} {t['baseline']:10.1f} {t['this tree']:10.1f} "
                    f"{t['this tree'] / t['baseline']:7.3f}{more}")

        for r in range(args.rounds):
            t = {}
            for name, exe in exes.items():
                t[name] = float(subprocess.run([str(exe)], check=True, capture_output=True,
                                               text=True).stdout.split()[0])
                best[name] = min(best[name], t[name])
            print(row(str(r + 1), t))
        ratio = best["this tree"] / best["baseline"]
        print(row("best", best))
        goal = GOAL_NS / BASELINE_NS
        print(f"goal: {GOAL_NS:.0f} ns where the baseline took {BASELINE_NS:.0f} ns, i.e. a ratio "
              f"<= {goal:.3f}: {'met' if ratio <= goal else 'not met'}; this tree at the "
              f"baseline's {BASELINE_NS:.0f} ns would take {ratio * BASELINE_NS:.0f} ns")
        if args.ir:
            if shutil.which("valgrind") is None:
                print("--ir needs valgrind", file=sys.stderr)
                return 2
            for name, folder, masked in (("baseline", "base", False), ("this tree", "now", True)):
                exe = _build(Path(tmp) / folder, masked, 2000, 1, True)
                print(f"{name}: {_ir(exe, 2000):.0f} x86-64 instructions per call")
    return 0


if __name__ == "__main__":
    sys.exit(main())
