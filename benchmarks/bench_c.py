"""ns per call of every generated kernel and wrapper step, next to its CasADi instruction count.

    .venv/bin/python benchmarks/bench_c.py [SYSTEM ...] [--calls N]

Generates the library into a temporary folder, writes a C timing program (inputs: the first
golden vector of each kernel), builds it with -O2 (double and float) and prints ns/call (the
fastest of 20 blocks of calls: the minimum filters out the neighbours' bursts),
``f.n_instructions()`` (includes input/output instructions) and ns per instruction. Products in the
laws are bracketed vectors-first (Theta (phi v)), so n_instructions is the straight-line op count.
Wrapper entry points are timed for both estimate structures (full, masked) with their ratio.

``--ir`` also runs the double build under ``valgrind --tool=callgrind`` (``--ir-calls`` calls per
loop, one callgrind dump per loop via client requests) and prints x86-64 instructions executed
per call (Ir): unlike ns, independent of the machine's load, so before/after comparisons on a
shared box are meaningful.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from elsync.derive import precision as P
from elsync.derive import systems
from elsync.derive.codegen import generate, golden
from elsync.derive.codegen.laws import build
from elsync.derive.derivation import derive
from elsync.derive.regressors.structure import STRUCTURES

C_MAIN = r"""
#include <stdio.h>
#include <time.h>
#include "%(system)s.h"
#ifdef BENCH_IR /* instruction counts under valgrind --tool=callgrind, one dump per loop */
#include <valgrind/callgrind.h>
#define IR_BEGIN() CALLGRIND_ZERO_STATS
#define IR_END(tag) CALLGRIND_DUMP_STATS_AT(tag)
#else
#define IR_BEGIN() ((void)0)
#define IR_END(tag) ((void)0)
#endif
static double now(void) {
  struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec * 1e9 + t.tv_nsec;
}
static volatile %(system)s_real sink;
/* ns per call: the fastest of BLOCKS blocks of n / BLOCKS calls (the minimum filters out the
 * neighbours' bursts on a shared machine); under callgrind all n calls count. */
#define BLOCKS 20
#define TIME(best, body) do { int blk_; best = 1e30; \
    for (blk_ = 0; blk_ < BLOCKS; ++blk_) { double t_ = now(); \
      for (i = 0; i < n / BLOCKS; ++i) { body; } \
      t_ = (now() - t_) / (n / BLOCKS); if (t_ < best) best = t_; } } while (0)
%(data)s
int main(void) {
  long i, n = %(calls)d;
  double best;
%(body)s
  return 0;
}
"""

KERNEL = r"""  {
    const %(system)s_real *arg[%(k)s_SZ_ARG + 1] = {0};
    %(system)s_real *res[%(k)s_SZ_RES + 1] = {0};
    %(system)s_int iw[%(k)s_SZ_IW + 1];
    %(system)s_real w[%(k)s_SZ_W + 1];
%(bind)s
    IR_BEGIN();
    TIME(best, %(k)s(arg, res, iw, w, 0); sink = res[0][0]);
    IR_END("%(entry)s");
    printf("%(entry)s %%.1f\n", best);
  }
"""

STEP = r"""  {
    %(system)s_gains_t g = {50, 10, 10, 10, {0}};
    %(system)s_limits_t lim;
    %(system)s_state_t xi, xj;
    %(system)s_leader_t lead = {0}, dl;
    %(system)s_follower_t foll = {0}, df;
    %(system)s_output_t o;
    %(system)s_leader_mask_t lm;
    %(system)s_follower_mask_t fm;
    %(system)s_real r[%(S)s_NQ] = {0};
    int k, s;
    char mark[64];
    for (k = 0; k < %(S)s_NQ; ++k) {
      g.Lambda[k] = 1; lim.tau_max[k] = 1; lim.delta[k] = 0.1f;
      xi.q[k] = 0.1f; xi.qd[k] = 0.1f; xj.q[k] = 0.2f; xj.qd[k] = -0.1f;
    }
    lim.mu = 1; lim.m_min = 0.01f;
    static const char *const tags[] = {%(tags)s};
    for (s = 0; s < %(S)s_N_STRUCTURES; ++s) {
      const char *tag = tags[s];
      %(system)s_leader_mask_init((%(system)s_structure_t)s, &lm);
      %(system)s_follower_mask_init((%(system)s_structure_t)s, &fm);
      IR_BEGIN();
      TIME(best, %(system)s_leader_step(&xi, r, &g, &lim, &lm, 1e-7f, &lead, &o); sink = o.tau[0]);
      snprintf(mark, sizeof mark, "wrapper:leader_step:%%s", tag); IR_END(mark);
      printf("wrapper:leader_step:%%s %%.1f\n", tag, best);
      IR_BEGIN();
      TIME(best, %(system)s_follower_step(&xj, &xi, o.tau, &g, &lim, &fm, 1e-7f, &foll, &o);
           sink = o.tau[0]);
      snprintf(mark, sizeof mark, "wrapper:follower_step:%%s", tag); IR_END(mark);
      printf("wrapper:follower_step:%%s %%.1f\n", tag, best);
      IR_BEGIN();
      TIME(best, %(system)s_leader_control_rates(&xi, r, &g, &lim, &lm, &lead, &o, &dl);
           sink = o.tau[0]);
      snprintf(mark, sizeof mark, "wrapper:leader_control_rates:%%s", tag); IR_END(mark);
      printf("wrapper:leader_control_rates:%%s %%.1f\n", tag, best);
      IR_BEGIN();
      TIME(best, %(system)s_follower_control_rates(&xj, &xi, o.tau, &g, &lim, &fm, &foll, &o,
                                                  &df);
           sink = o.tau[0]);
      snprintf(mark, sizeof mark, "wrapper:follower_control_rates:%%s", tag); IR_END(mark);
      printf("wrapper:follower_control_rates:%%s %%.1f\n", tag, best);
    }
  }
"""


def program(system: str, laws, calls: int) -> str:
    """The C timing program of ``system``."""
    data, body = [], []
    for entry, f in laws.functions.items():
        ins, _ = golden.vectors(f, 1)[0]
        bind = []
        for i, x in enumerate(ins):
            vals = ", ".join(repr(float(v)) for v in x)
            data.append(f"static {system}_real in_{entry}_{i}[] = {{{vals}}};")
            bind.append(f"    arg[{i}] = in_{entry}_{i};")
        for j in range(f.n_out()):
            data.append(f"static {system}_real out_{entry}_{j}[{f.nnz_out(j)}];")
            bind.append(f"    res[{j}] = out_{entry}_{j};")
        body.append(KERNEL % {"system": system, "k": f.name(), "entry": entry,
                              "bind": "\n".join(bind)})
    tags = ", ".join(f"\"{s}\"" for s in STRUCTURES)  # in code order (derive.regressors.structure)
    body.append(STEP % {"system": system, "S": system.upper(), "tags": tags})
    return C_MAIN % {"system": system, "data": "\n".join(data), "body": "".join(body),
                     "calls": calls}


def instructions(folder: Path, exe: Path, calls: int) -> dict[str, float]:
    """Entry point -> x86-64 instructions per call (callgrind Ir of its loop / calls)."""
    if shutil.which("valgrind") is None:
        raise SystemExit("--ir needs valgrind (apt-get install valgrind)")
    out = folder / "cg"
    subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}.%p", str(exe)],
                   check=True, capture_output=True)
    ir: dict[str, float] = {}
    for dump in sorted(folder.glob("cg.*")):
        text = dump.read_text()
        tag = re.search(r"^desc: Trigger: Client Request: (\S+)", text, re.M)
        total = re.search(r"^(?:totals|summary): (\d+)", text, re.M)
        if tag and total:
            ir[tag.group(1)] = int(total.group(1)) / calls
    return ir


def run(system: str, calls: int, ir_calls: int = 0) -> None:
    """Print the table of one system (``ir_calls`` > 0: also instructions per call)."""
    der = derive(systems.load(system))
    laws = build(der)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / system
        generate(der, folder, [])
        (folder / "bench.c").write_text(program(system, laws, calls))
        results = {}
        for tag, b in (("f64", "double"), ("f32", "float")):
            extra = P.defines(system, b) + (["-Wno-double-promotion"] if b == "float" else [])
            kern = P.kernels_file(system, b)
            exe = folder / f"bench_{tag}"
            subprocess.run(["gcc", "-std=gnu99", "-O2", "-ffp-contract=off", *extra, "-I",
                            str(folder), str(folder / "bench.c"), str(folder / f"{system}.c"),
                            str(folder / kern), "-lm", "-o", str(exe)], check=True)
            out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout
            results[tag] = dict(line.split() for line in out.splitlines())
        ir: dict[str, float] = {}
        if ir_calls:
            (folder / "bench_ir.c").write_text(program(system, laws, ir_calls))
            exe = folder / "bench_ir"
            subprocess.run(["gcc", "-std=gnu99", "-O2", "-ffp-contract=off", "-DBENCH_IR", "-I",
                            str(folder), str(folder / "bench_ir.c"), str(folder / f"{system}.c"),
                            str(folder / f"{system}_kernels.c"), "-lm", "-o", str(exe)],
                           check=True)
            ir = instructions(folder, exe, ir_calls)
    print(f"\n{system}: {calls} calls each, gcc -O2 (ns/call; instr = f.n_instructions())")
    print(f"{'entry point':40s} {'instr':>6s} {'f64 ns':>8s} {'f32 ns':>8s} {'ns/instr':>9s}"
          + (f" {'Ir/call':>8s}" if ir else ""))
    for entry in results["f64"]:
        f = laws.functions.get(entry) if not entry.startswith("wrapper:") else None
        instr = f.n_instructions() if f is not None else None
        t64, t32 = float(results["f64"][entry]), float(results["f32"][entry])
        ratio = f"{t64 / instr:9.3f}" if instr else f"{'-':>9s}"
        cost = f" {ir[entry]:8.0f}" if entry in ir else ""
        print(f"{entry:40s} {instr if instr else '-':>6} {t64:8.1f} {t32:8.1f} {ratio}{cost}")
    for role in ("leader_step", "follower_step", "leader_control_rates",
                 "follower_control_rates"):
        full = float(results["f64"][f"wrapper:{role}:full"])
        masked = float(results["f64"][f"wrapper:{role}:masked"])
        print(f"ratio full / masked {role:24s} {full / masked:6.2f} (f64)")


def main(argv: list[str] | None = None) -> int:
    """Command line."""
    ap = argparse.ArgumentParser()
    ap.add_argument("systems", nargs="*", default=["spacecraft", "pendulum"])
    ap.add_argument("--calls", type=int, default=200_000)
    ap.add_argument("--ir", action="store_true",
                    help="also x86-64 instructions per call under valgrind (load-independent)")
    ap.add_argument("--ir-calls", type=int, default=2000)
    args = ap.parse_args(argv)
    for name in args.systems:
        run(name, args.calls, args.ir_calls if args.ir else 0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
