"""Census of generated chains through the whole pipeline (issue 23): every form a user may write a
planar chain in ends in a complete tree or a typed refusal, never a traceback.

    python benchmarks/chain_census.py [--systems 40] [--seed 0] [--no-codegen] [--max-joints 3]

Draws ``--systems`` chains (seeded) from every combination of joint sequence (revolute R,
prismatic P, 1 to ``--max-joints`` joints, at least one R), absolute or relative angles, the
Lagrangian raw / expanded / simplified, point masses or rigid links, random known lengths
(tests/test_chains.py builds them), runs each through ``pipeline.run`` (derive, every check,
C generation and self-test unless ``--no-codegen``; the override allowed, as a user with
``--allow-failed-checks``) under the per-check wall-clock budget (``ELSYNC_CHECK_SECONDS``,
default here 60 s), and prints one line per system and the counts: derived (a complete tree,
with or without C), refused by error type, tracebacks (any other exception: must be 0).
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import random
import sys
import tempfile
import time
import traceback
from collections import Counter
from pathlib import Path

import sympy as sp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from test_chains import chain  # noqa: E402  (the tests' generator: one home)

from elsync.derive import pipeline  # noqa: E402
from elsync.derive.errors import ElsyncError  # noqa: E402
from elsync.derive.mechanics.model import spec_from_fields  # noqa: E402


def designs(max_joints: int) -> list[tuple]:
    """Every (joints, absolute, form, bodies) combination, in a fixed order."""
    seqs = [s for n in range(1, max_joints + 1) for s in itertools.product("RP", repeat=n)
            if "R" in s]
    return list(itertools.product(seqs, (True, False), ("raw", "expanded", "simplified"),
                                  ("points", "links")))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--systems", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-joints", type=int, default=3)
    ap.add_argument("--no-codegen", action="store_true")
    args = ap.parse_args(argv)
    os.environ.setdefault("ELSYNC_CHECK_SECONDS", "60")
    rng = random.Random(args.seed)
    pool = designs(args.max_joints)
    picked = rng.sample(pool, min(args.systems, len(pool)))
    counts: Counter[str] = Counter()
    rows = []
    t_all = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for i, (joints, absolute, form, bodies) in enumerate(picked):
            lengths = [sp.Rational(rng.randint(1, 8), 4) for _ in joints]
            name = f"chain{i:03d}"
            what = (f"{''.join(joints)} {'absolute' if absolute else 'relative'} {form} "
                    f"{bodies} l={','.join(str(x) for x in lengths)}")
            t0 = time.perf_counter()
            try:
                spec = spec_from_fields(name, **chain(list(joints), absolute, lengths, form,
                                                      bodies))
                out = pipeline.run(spec, Path(tmp), allow_failed=True, force=True,
                                   codegen=not args.no_codegen)
                kind = f"derived ({out.library})"
                undecided = [r.name for r in out.checks if r.holds is None and r.required]
                if undecided:
                    kind += " with undecided required checks"
            except ElsyncError as err:
                kind = f"refused: {type(err).__name__}"
                what += f"  [{str(err)[:90]}]"
            except Exception:  # noqa: BLE001 - the census counts them
                kind = "TRACEBACK"
                what += "\n" + traceback.format_exc()
            dt = time.perf_counter() - t0
            counts[kind] += 1
            rows.append({"system": name, "design": what, "outcome": kind, "seconds": round(dt, 2)})
            print(f"{name} {dt:6.1f} s  {kind:<40} {what}", flush=True)
    print(f"\n{len(picked)} systems in {time.perf_counter() - t_all:.0f} s "
          f"(of {len(pool)} designs; seed {args.seed}):")
    for kind, c in sorted(counts.items()):
        print(f"  {c:4d}  {kind}")
    print(f"  tracebacks: {counts['TRACEBACK']}")
    print(json.dumps({"counts": dict(counts)}, sort_keys=True))
    return 1 if counts["TRACEBACK"] else 0


if __name__ == "__main__":
    sys.exit(main())
