"""Benchmark of the derivation (run by ``make bench-derive``).

Prints one table: per system (every shipped one, then n-link planar arms in physical parameters,
regrouped into base parameters, n = 1 .. 6) the wall time of each stage of ``derive``:
Lagrange (M, C, G), properties (symmetry, definiteness, skew), regressors (M, C, G and their
checks), cross-agent regressors (existence decided, forms and checks), propositions, theorems
(every estimate structure), and the total, against the goals of issue 10 (spacecraft,
spacecraft_mrp and spacecraft_full <= 10 s, planar_arm3 <= 30 s) and of issue 23 (the URDF
chains tests/data/arm2_3d.urdf and scara2.urdf, their masses unknown as ``elsync derive`` takes
them: <= 60 s); then every check that is undecided (per structure) with its reason (one over
its time budget, derive/budget.py, says so). Each system runs in a fresh process (imports not
counted) with a wall-clock budget (``--budget``); a system over it is reported as such, never
waited for.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

from elsync.derive import systems

DATA = Path(__file__).resolve().parents[1] / "tests" / "data"

STAGES = ("dynamics", "properties", "regressors", "cross", "propositions", "theorems")
HEADS = ("Lagrange/MCG", "properties", "regressors", "cross-agent", "propositions", "theorems")
GOALS = {
    "spacecraft": 10.0,
    "spacecraft_mrp": 10.0,
    "spacecraft_full": 10.0,
    "planar_arm3": 30.0,
    "arm2_3d.urdf": 60.0,
    "scara2.urdf": 60.0,
}
URDFS = ("arm2_3d.urdf", "scara2.urdf")  # in tests/data/

CHILD = r"""
import json, sys, time
from elsync.derive.regressors import structure
from elsync.derive import systems
from elsync.derive.derivation import derive
from elsync.derive.mechanics.model import spec_from_fields
from elsync.derive.systems._planar_arm import planar_arm_physical

name = sys.argv[1]
if name.endswith(".urdf"):
    from pathlib import Path
    from elsync.derive.mechanics import urdf
    spec = urdf.system(Path(sys.argv[2]) / name)
elif name.startswith("arm"):
    n = int(name[3:])
    spec = spec_from_fields(name, DESCRIPTION="bench", KIND="lagrangian", **planar_arm_physical(n))
else:
    spec = systems.load(name)
marks = []
t0 = time.perf_counter()
def mark(m):
    marks.append((m, time.perf_counter() - t0))
    print("MARK", m, flush=True)
d = derive(spec, mark)
total = time.perf_counter() - t0
at = dict(marks)
c = d.checks
def s(names):
    return sum(c[k].seconds for k in names if k in c)
first_theorem = min(t for m, t in marks if m.startswith("theorems"))
out = {
    "dynamics": at["M_symmetric"] - at["dynamics"],
    "properties": at["regressors"] - at["M_symmetric"],
    "regressors": s(["regressor_M", "regressor_C", "regressor_G"]),
    "cross": s(["regressor_M2M1", "regressor_M2M1C1", "regressor_M2M1G1"]),
    "propositions": s([k for k in c if k.startswith("proposition")]),
    "theorems": total - first_theorem,  # every structure
    "total": total,
    "P": len(spec.parameters),
}
# Building the regressors (own, then cross-agent with M_i^-1) happens before their checks: split
# it by timing the own M, C, G factorization again (not cached; the inverse M_i^-1 is, so the
# cross-agent part is the rest).
from elsync.derive.regressors.regressor import try_factorize
t = time.perf_counter()
for key in ("M", "C", "G"):
    try_factorize(key, getattr(d.dynamics, key), spec.parameters)
own_build = time.perf_counter() - t
build = at["regressor_M"] - at["regressors"]
out["regressors"] += min(own_build, build)
out["cross"] += max(build - own_build, 0.0)
undecided = []
def note(k, chk, suffix=""):
    if chk.holds is None:
        undecided.append([k + suffix, chk.decision.why])
        return
    for part, pd in chk.parts.items():  # undecided parts of a decided theorem
        if pd.holds is None:
            undecided.append([f"{k}[{part}]{suffix}", pd.why])
for k, chk in c.items():
    note(k, chk)
for sname in structure.STRUCTURES:
    if sname == structure.DEFAULT:
        continue
    for k, chk in d.structures[sname].items():
        note(k, chk, f" ({sname})")
out["undecided"] = undecided
print(json.dumps(out))
"""


def run(name: str, budget: float) -> dict:
    """Stage seconds of one system in a fresh process; {"over": the last stage reached} when
    over ``budget`` seconds."""
    try:
        out = subprocess.run(
            [sys.executable, "-c", CHILD, name, str(DATA)],
            check=True,
            capture_output=True,
            text=True,
            timeout=budget,
        )
    except subprocess.TimeoutExpired as err:
        text = err.stdout.decode() if isinstance(err.stdout, bytes) else (err.stdout or "")
        reached = [line[5:] for line in text.splitlines() if line.startswith("MARK ")]
        return {"over": reached[-1] if reached else "start"}
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--budget", type=float, default=300.0, help="seconds per system (300)")
    p.add_argument("--max-arm", type=int, default=6, help="largest n-link arm (6)")
    p.add_argument("--only", nargs="*", help="systems or armN names to run (default: all)")
    args = p.parse_args()
    names = systems.names() + list(URDFS) + [f"arm{n}" for n in range(1, args.max_arm + 1)]
    if args.only:
        names = [n for n in names if n in args.only]
    head = f"  {'system':<16} {'P':>2} " + " ".join(f"{s:>12}" for s in HEADS)
    print("derive + every check (all estimate structures), per stage (s, wall, fresh process)")
    print(head + f" {'total':>8}  goal")
    undecided: dict[str, list] = {}
    for name in names:
        t = time.perf_counter()
        r = run(name, args.budget)
        if "over" in r:
            wall = time.perf_counter() - t
            print(f"  {name:<16}    over the budget of {args.budget:.0f} s ({wall:.0f} s), "
                  f"stopped in: {r['over']}", flush=True)
            continue
        goal = ""
        if name in GOALS:
            verdict = "met" if r["total"] <= GOALS[name] else "MISSED"
            goal = f"  <= {GOALS[name]:.0f} s: {verdict}"
        cells = " ".join(f"{r[s]:12.2f}" for s in STAGES)
        print(f"  {name:<16} {r['P']:>2} {cells} {r['total']:8.2f}{goal}", flush=True)
        undecided[name] = r.get("undecided", [])
    print("\nundecided checks (name: reason)")
    for name, rows in undecided.items():
        if not rows:
            print(f"  {name}: none")
            continue
        print(f"  {name}:")
        for check, why in rows:
            short = " ".join(str(why).split())
            short = short if len(short) <= 150 else short[:147] + "..."
            print(f"    {check}: {short}")


if __name__ == "__main__":
    main()
