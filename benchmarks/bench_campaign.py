"""Campaign throughput: runs/s on a LocalCluster with 1 and 2 workers, and the per-run overhead
of the campaign machinery over bare ``simulate`` calls of the same runs.

    python benchmarks/bench_campaign.py [--campaign paper_mu1_dispersions] [--runs 16]
                                        [--full 1000]

* bare: ``simulate(scenario)`` of runs 0..R-1 in this process (scenarios built beforehand); also
  with ``metrics`` (what ``make simulate`` computes, without writing files).
* in-process machinery: ``evaluate.run`` (realize inputs, validate, simulate, metrics, criteria,
  trajectory hash) of the same runs.
* Dask: the same runs through ``execute`` (scatter, tasks, Parquet part per task) on a warm
  LocalCluster of 1, then 2 single-threaded worker processes. Overhead = (1 / runs/s on 1
  worker) / bare - 1.
* ``--full N``: an N-run campaign end to end (cluster start, every run, compaction, report) on
  2 workers, as ``make campaign CAMPAIGN=... RUNS=N`` does.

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

from distributed import Client  # noqa: E402

from runtime.campaign import spec  # noqa: E402
from runtime.campaign.evaluate import run, scenario_of  # noqa: E402
from runtime.campaign.execute import execute, local_cluster  # noqa: E402
from runtime.campaign.store import Store  # noqa: E402
from runtime.metrics import metrics  # noqa: E402
from runtime.simulate import simulate  # noqa: E402


def bare(camp: spec.Campaign, ids: list[int]) -> tuple[float, float]:
    """Seconds per run: simulate only, simulate + metrics."""
    scs = [scenario_of(camp, i)[0] for i in ids]
    simulate(scs[0])  # library loaded, caches warm
    t0 = time.perf_counter()
    for sc in scs:
        simulate(sc)
    t1 = time.perf_counter()
    for sc in scs:
        metrics(simulate(sc))
    t2 = time.perf_counter()
    return (t1 - t0) / len(ids), (t2 - t1) / len(ids)


def machinery(camp: spec.Campaign, ids: list[int]) -> float:
    """Seconds per run of evaluate.run in this process."""
    t0 = time.perf_counter()
    for i in ids:
        run(camp, i)
    return (time.perf_counter() - t0) / len(ids)


def dask_rate(camp: spec.Campaign, workers: int, tmp: Path) -> float:
    """runs/s of ``execute`` on a warm LocalCluster with ``workers`` processes."""
    with local_cluster(workers) as cluster, Client(cluster) as client:
        warm = camp.with_runs(workers)
        with Store(tmp / f"warm{workers}", warm) as st:
            execute(warm, client, st, progress=False)   # plugin setup, imports, first runs
        with Store(tmp / f"w{workers}", camp) as st:
            t0 = time.perf_counter()
            out = execute(camp, client, st, progress=False)
            dt = time.perf_counter() - t0
    assert out.stored == camp.runs and not out.lost
    return camp.runs / dt


def full(name: str, n: int, tmp: Path) -> float:
    """Wall seconds of an n-run campaign end to end on 2 workers (the CLI)."""
    import subprocess

    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "runtime", "campaign", "run", name, "--runs", str(n),
                    "--workers", "2", "--root", str(tmp / "full")], check=True,
                   cwd=Path(__file__).resolve().parents[1])
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--campaign", default="paper_mu1_dispersions")
    ap.add_argument("--runs", type=int, default=16, help="runs per measurement")
    ap.add_argument("--full", type=int, default=0, help="also time an N-run campaign")
    a = ap.parse_args()
    camp = spec.load(a.campaign, a.runs)
    ids = list(range(a.runs))
    print(f"campaign {camp.name}, runs 0..{a.runs - 1}; load average before "
          f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs (shared machine)")
    b_sim, b_met = bare(camp, ids)
    m = machinery(camp, ids)
    with tempfile.TemporaryDirectory() as td:
        r1 = dask_rate(camp, 1, Path(td))
        r2 = dask_rate(camp, 2, Path(td))
        b_sim2, b_met2 = bare(camp, ids)
        b_sim, b_met = min(b_sim, b_sim2), min(b_met, b_met2)
        print(f"bare simulate            {b_sim:8.3f} s/run   (+ metrics {b_met:.3f} s/run)")
        print(f"evaluate.run in-process  {m:8.3f} s/run   overhead vs simulate "
              f"{100 * (m / b_sim - 1):+.1f} %, vs simulate+metrics {100 * (m / b_met - 1):+.1f} %")
        print(f"Dask 1 worker            {r1:8.2f} runs/s  ({1 / r1:.3f} s/run; overhead vs "
              f"simulate {100 * (1 / r1 / b_sim - 1):+.1f} %, vs simulate+metrics "
              f"{100 * (1 / r1 / b_met - 1):+.1f} %)")
        print(f"Dask 2 workers           {r2:8.2f} runs/s  (speed-up {r2 / r1:.2f}x over 1 "
              "worker; goal >= 1.7x)")
        if a.full:
            t = full(camp.name, a.full, Path(td))
            print(f"{a.full}-run campaign end to end (2 workers, cluster start, report): "
                  f"{t:.1f} s ({a.full / t:.2f} runs/s; goal <= 180 s for 1000)")
    print(f"load average after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
