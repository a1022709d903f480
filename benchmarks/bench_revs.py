"""Campaign throughput of this checkout against a git revision, in the same run (issue 24).

    .venv/bin/python benchmarks/bench_revs.py [--against 9c0fc31] [--campaign paper_mu1_full]
                                              [--runs 16] [--rounds 3]

The revision is checked out into a temporary git worktree; each round runs, in a child process
per checkout (one core each, one after the other), the campaign's runs 0 .. runs-1 through
``evaluate.run`` (realize the run's inputs, validate, simulate, metrics, criteria) after one
warm-up run, and reports runs/s. Rounds alternate the two checkouts; each figure is the fastest
round (the minimum filters out the neighbours' bursts); the ratio is this checkout / the
revision. Commit and load average are printed.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks.bench_peer import context  # noqa: E402

CHILD = r"""
import sys, time
from elsync.runtime.campaign import spec
from elsync.runtime.campaign.evaluate import run
camp = spec.load(sys.argv[1])
n = int(sys.argv[2])
run(camp, 0)
t0 = time.perf_counter()
for i in range(n):
    run(camp, i)
print(n / (time.perf_counter() - t0))
"""


def rate(checkout: Path, campaign: str, runs: int) -> float:
    """runs/s of ``runs`` campaign runs in a child process importing ``checkout``'s elsync."""
    env = {**os.environ, "PYTHONPATH": str(checkout)}
    out = subprocess.run([sys.executable, "-c", CHILD, campaign, str(runs)], cwd=checkout,
                         env=env, capture_output=True, text=True, check=True).stdout
    return float(out.split()[-1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--against", default="9c0fc31", help="the baseline revision")
    ap.add_argument("--campaign", default="paper_mu1_full")
    ap.add_argument("--runs", type=int, default=16)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args(argv)
    print(context())
    with tempfile.TemporaryDirectory() as d:
        base = Path(d) / "base"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(base),
                        args.against], check=True, capture_output=True)
        try:
            best = {"this": 0.0, args.against: 0.0}
            for _ in range(args.rounds):
                best[args.against] = max(best[args.against],
                                         rate(base, args.campaign, args.runs))
                best["this"] = max(best["this"], rate(ROOT, args.campaign, args.runs))
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(base)],
                           check=False, capture_output=True)
    print(f"{args.campaign}, runs 0-{args.runs - 1}, one core, fastest of {args.rounds} "
          f"alternating rounds: {args.against} {best[args.against]:.2f} runs/s, this checkout "
          f"{best['this']:.2f} runs/s: {best['this'] / best[args.against]:.2f}x")
    print(context())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
