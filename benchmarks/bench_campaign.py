"""Campaign throughput: runs/s on a LocalCluster with 1 and 2 workers, and the per-run overhead
of the campaign machinery over bare ``simulate`` calls of the same runs.

    python benchmarks/bench_campaign.py [--campaign paper_mu1_full] [--runs 16]
                                        [--dask-runs 64] [--rounds 2] [--full 1000]

* paired: for each run id, bare ``simulate(scenario)`` (scenario built beforehand), then
  ``evaluate.run`` of the same id (realize inputs, validate, simulate, metrics, criteria,
  trajectory hash), back to back; the overhead is the median of the per-pair ratios, so this
  VM's drift (±30 % over minutes) cancels.
* Dask: the same kind of runs through ``execute`` (scatter, tasks, a Parquet part per task) on
  two warm LocalClusters of 1 and 2 single-threaded worker processes, in alternating rounds,
  each round preceded by a bare in-process pass over the same runs; best round of each.
  Overhead = bare runs/s / 1-worker runs/s - 1, speed-up = 2-worker / 1-worker runs/s, each
  per round (measurements minutes apart are not compared) and their median.
* ``--full N``: an N-run campaign end to end (cluster start, every run, compaction, report) on
  2 workers, as ``make campaign CAMPAIGN=... RUNS=N`` does; printed with the runs' own wall time
  per worker (how busy the workers were) and bare ``simulate`` s/run of runs 0-7 just before and
  after (how fast this VM was).

The machine load (os.getloadavg) is printed: on a shared box the ratios are what they are.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from distributed import Client  # noqa: E402

from elsync.runtime.campaign import spec  # noqa: E402
from elsync.runtime.campaign.evaluate import run, scenario_of  # noqa: E402
from elsync.runtime.campaign.execute import auto_batch, execute, local_cluster  # noqa: E402
from elsync.runtime.campaign.store import Store  # noqa: E402
from elsync.runtime.simulate import simulate  # noqa: E402


def paired(camp: spec.Campaign, ids: list[int], rounds: int) -> tuple[float, float, float]:
    """Interleaved pairs, adjacent in time (robust to this VM's drift): for each run id, bare
    ``simulate`` of the prebuilt scenario, then ``evaluate.run`` of the same id. Returns
    (median of run/simulate ratios - 1, bare s/run, machinery s/run) (medians)."""
    scs = [scenario_of(camp, i)[0] for i in ids]
    simulate(scs[0])  # library loaded, caches warm
    run(camp, ids[0])
    ratios, sims, runs = [], [], []
    for _ in range(rounds):
        for i, sc in zip(ids, scs, strict=True):
            t0 = time.perf_counter()
            simulate(sc)
            t1 = time.perf_counter()
            run(camp, i)
            t2 = time.perf_counter()
            sims.append(t1 - t0)
            runs.append(t2 - t1)
            ratios.append((t2 - t1) / (t1 - t0))
    return (float(np.median(ratios)) - 1, float(np.median(sims)), float(np.median(runs)))


def bare_rate(scs: list) -> float:
    """runs/s of bare ``simulate`` over prebuilt scenarios in this process."""
    t0 = time.perf_counter()
    for sc in scs:
        simulate(sc)
    return len(scs) / (time.perf_counter() - t0)


def dask_rates(camp: spec.Campaign, batch: int, rounds: int, tmp: Path) -> dict[str, list]:
    """Alternating rounds on two warm LocalClusters (1 and 2 single-threaded workers), each round
    preceded by a bare in-process pass over the same runs: runs/s per round of each."""
    scs = [scenario_of(camp, i)[0] for i in range(camp.runs)]
    out: dict[str, list] = {"bare": [], "1": [], "2": []}
    with local_cluster(1) as c1, Client(c1) as k1, local_cluster(2) as c2, Client(c2) as k2:
        for w, k in (("1", k1), ("2", k2)):
            warm = camp.with_runs(2 * int(w))
            with Store(tmp / f"warm{w}", warm) as st:
                execute(warm, k, st, progress=False)   # plugin setup, imports, first runs
        for r in range(rounds):
            out["bare"].append(bare_rate(scs))
            for w, k in (("1", k1), ("2", k2)):
                with Store(tmp / f"w{w}-{r}", camp) as st:
                    t0 = time.perf_counter()
                    res = execute(camp, k, st, batch=batch, progress=False)
                    out[w].append(camp.runs / (time.perf_counter() - t0))
                assert res.stored == camp.runs and not res.lost
    return out


def full(name: str, n: int, tmp: Path) -> float:
    """Wall seconds of an n-run campaign end to end on 2 workers (the CLI)."""
    import subprocess

    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "elsync", "campaign", "run", name, "--runs", str(n),
                    "--workers", "2", "--root", str(tmp / "full")], check=True,
                   cwd=Path(__file__).resolve().parents[1])
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--campaign", default="paper_mu1_full")
    ap.add_argument("--runs", type=int, default=16, help="run ids of the paired measurement")
    ap.add_argument("--dask-runs", type=int, default=64, help="runs per Dask measurement")
    ap.add_argument("--rounds", type=int, default=2, help="repetitions of each measurement")
    ap.add_argument("--full", type=int, default=0, help="also time an N-run campaign")
    a = ap.parse_args()
    camp = spec.load(a.campaign, a.runs)
    print(f"campaign {camp.name}; load average before {os.getloadavg()[0]:.2f} on "
          f"{os.cpu_count()} CPUs (shared machine)")
    over, b_sim, m = paired(camp, list(range(a.runs)), a.rounds)
    print(f"paired, {a.runs} run ids x {a.rounds}: bare simulate {b_sim:.3f} s/run, "
          f"evaluate.run {m:.3f} s/run; overhead (median of pair ratios) {100 * over:+.1f} % "
          "(goal <= 10 %)")
    dcamp = spec.load(a.campaign, a.dask_runs)
    # The batch a 1000-run campaign uses on 2 workers, but at least 4 tasks per worker here.
    batch = max(1, min(auto_batch(1000, 2), a.dask_runs // 8))
    with tempfile.TemporaryDirectory() as td:
        r = dask_rates(dcamp, batch, a.rounds, Path(td))
        best = {k: max(v) for k, v in r.items()}
        over_r = [b / w - 1 for b, w in zip(r["bare"], r["1"], strict=True)]
        speed_r = [w2 / w1 for w1, w2 in zip(r["1"], r["2"], strict=True)]
        print(f"Dask, {a.dask_runs} runs, batch {batch}, {a.rounds} alternating rounds; runs/s "
              f"per round: bare {fmt(r['bare'])}, 1 worker {fmt(r['1'])}, 2 workers "
              f"{fmt(r['2'])}")
        print(f"Dask 1 worker overhead vs bare simulate: per round "
              f"{' / '.join(f'{100 * o:+.1f}' for o in over_r)} %, median "
              f"{100 * float(np.median(over_r)):+.1f} % (best rounds "
              f"{100 * (best['bare'] / best['1'] - 1):+.1f} %; goal <= 10 %)")
        print(f"Dask 2 workers / 1 worker: per round {fmt(speed_r)}, median "
              f"{float(np.median(speed_r)):.2f}x (best rounds {best['2'] / best['1']:.2f}x; "
              "goal >= 1.7x)")
        if a.full:
            # this VM's speed drifts by tens of % over minutes: bare s/run of runs 0-7 just
            # before and after say how fast it was; the runs' own wall times (measured in the
            # workers) say how busy the 2 workers were
            probe = [scenario_of(dcamp, i)[0] for i in range(8)]
            before = 1 / bare_rate(probe)
            t = full(camp.name, a.full, Path(td))
            after = 1 / bare_rate(probe)
            busy = float(pd.read_parquet(Path(td) / "full" / camp.name / "results.parquet")
                         ["wall_s"].sum()) / 2
            print(f"{a.full}-run campaign end to end (2 workers, cluster start, report): "
                  f"{t:.1f} s ({a.full / t:.2f} runs/s; goal <= 180 s for 1000); the runs' own "
                  f"wall time {busy:.1f} s per worker ({100 * busy / t:.0f} % of the elapsed "
                  f"time); bare simulate of runs 0-7: {before:.3f} s/run before, {after:.3f} "
                  "after")
    print(f"load average after {os.getloadavg()[0]:.2f}")


def fmt(v: list[float]) -> str:
    return " / ".join(f"{x:.2f}" for x in v)


if __name__ == "__main__":
    main()
