"""Running a campaign on ``dask.distributed``: a LocalCluster of worker processes on 127.0.0.1
(sized to the machine) unless a scheduler address is given, then nothing is started locally.

The campaign object is scattered to the workers once; a worker plugin compiles (content-hash
cached) and loads the generated library and the system description once per worker process, so
a task only simulates. Tasks are batches of run ids; each finished batch is written to the store
at once, so an interrupt loses nothing that finished. Dask retries the tasks of a lost worker.
"""

from __future__ import annotations

import logging
import os
import sys
import time
import uuid
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import dask
from distributed import Client, LocalCluster, as_completed
from distributed.diagnostics.plugin import WorkerPlugin

from .. import native
from ..build import library_path
from .errors import StoreError
from .evaluate import run_batch
from .spec import Campaign, scenario
from .store import Store, read_table

log = logging.getLogger("runtime.campaign")


class SystemPlugin(WorkerPlugin):
    """Prepare a worker process once: validate the base scenario (reads the system layout) and
    compile/load its runtime library (cached by content hash); check that the worker's library
    is the client's (same generated sources and flags)."""

    name = "elsync-system"

    def __init__(self, camp: Campaign, library_id: str) -> None:
        self.camp = camp
        self.library_id = library_id

    def setup(self, worker) -> None:  # noqa: D102 - WorkerPlugin hook
        ident = library_id(self.camp)
        if ident != self.library_id:
            raise RuntimeError(f"worker {worker.address}: library {ident} differs from the "
                               f"client's {self.library_id} (another elsync version)")


def library_id(camp: Campaign) -> str:
    """Load the campaign's system and runtime library in this process; returns the library's
    cache id (``<system>-<sha>``, a hash of its sources and flags)."""
    sc = scenario(f"{camp.name}-base", camp.base_raw, camp.base_dir)
    native.load(sc.system.name, sc.system.folder)
    return library_path(sc.system.name, sc.system.folder).parent.name


def quiet_logs() -> None:
    """Dask's INFO chatter off (warnings and errors stay)."""
    for name in ("distributed", "distributed.http.proxy"):
        logging.getLogger(name).setLevel(logging.ERROR if name.endswith("proxy") else
                                         logging.WARNING)


def default_workers() -> int:
    """Worker processes for a local cluster: the CPUs this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


# Dask's periodic bookkeeping, slowed down for a local cluster whose processes share the
# workers' cores. Defaults: the worker's statistical profiler samples every thread every 10 ms,
# every server measures its event loop's tick every 20 ms, the system monitor samples CPU and
# memory every 0.5 s, a nanny polls its worker's memory every 0.1 s. Measured on 2 cores (idle
# 2-worker LocalCluster, 10 s): 11 % of one core with the defaults, 2 % with these. The
# dashboard keeps working (its CPU/memory plots update every 2 s; the profile page is empty).
# The nanny's MALLOC_TRIM_THRESHOLD_=65536 is not passed on: with it glibc returns the freed
# ~20 MB of every run's trajectory to the kernel and takes it back page by page at the next run
# (6400 page faults, 16 ms of system time per paper run, 7-11 % of its wall time, measured);
# without it the heap is reused (0 faults). OMP/MKL/OPENBLAS_NUM_THREADS=1 stay.
# A cluster given by --scheduler is the user's: its configuration is left alone.
LOCAL_DASK_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "500ms",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
}


def local_cluster(workers: int | None = None) -> LocalCluster:
    """A LocalCluster of single-threaded worker processes (:data:`LOCAL_DASK_CONFIG`);
    scheduler, workers and dashboards listen on 127.0.0.1 only.

    Authenticated: every connection is mutual TLS with a certificate authority and keys made
    for this cluster alone (Dask's ``Security.temporary()``, held in the memory of this
    process and its workers, never written to disk), so only this process can submit work: a
    process of another user (or of this user, without the keys) that connects to the scheduler
    or a worker fails the TLS handshake. The dashboards are plain HTTP on 127.0.0.1, read-only
    (no code runs from them)."""
    from distributed.security import Security

    quiet_logs()
    with dask.config.set(LOCAL_DASK_CONFIG):
        return LocalCluster(n_workers=workers or default_workers(), threads_per_worker=1,
                            processes=True, host="127.0.0.1", dashboard_address="127.0.0.1:0",
                            worker_dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR,
                            protocol="tls://", security=Security.temporary())


@dataclass
class Outcome:
    """What a call of :func:`execute` did: runs stored now, of which failed (status != ok), runs
    not stored (their task failed for good), elapsed wall time (s), interrupted or not."""

    stored: int
    failed: int
    lost: list[int]
    wall_s: float
    interrupted: bool
    stopped: bool = False  # the [stop] rule was met: the runs left were not needed


def prepare(client: Client, camp: Campaign) -> None:
    """Register the system plugin (every present and future worker)."""
    client.register_plugin(SystemPlugin(camp, library_id(camp)))


# Auto batch size: about TASKS_PER_WORKER tasks per worker, at most MAX_BATCH runs per task.
# Each task costs the scheduler and the client ~15-20 ms of CPU (task bookkeeping, the result's
# transfer, one Parquet part): with one run per task that is ~10 % of a paper run, taken from the
# cores the workers run on. Batches of up to 16 runs cut it ~10x; an interrupt or a lost worker
# costs at most the batches in flight (their runs are redone, never duplicated).
TASKS_PER_WORKER = 16
MAX_BATCH = 16


def auto_batch(todo: int, workers: int) -> int:
    """Runs per task for ``todo`` runs on ``workers`` workers (1 for small campaigns)."""
    return max(1, min(MAX_BATCH, todo // (max(1, workers) * TASKS_PER_WORKER)))


def stop_met(camp: Campaign, store: Store) -> bool:
    """The campaign's [stop] rule holds for the stored runs (see Store.headline)."""
    from .analysis import stop_reached

    assert camp.stop is not None
    k, n = store.headline()
    return stop_reached(k, n, camp.stop[0])


def execute(camp: Campaign, client: Client, store: Store, batch: int | None = None,
            progress: bool = True, on_batch: Callable[[int], None] | None = None) -> Outcome:
    """Run every run id < camp.runs not yet in ``store``, ``batch`` runs per Dask task (None:
    :func:`auto_batch` of the runs left and the workers connected now). ``on_batch(stored_so_far)``
    is called after each stored batch (tests use it to kill a worker or to interrupt)."""
    todo = sorted(set(range(camp.runs)) - store.done_ids())
    t0 = time.perf_counter()
    out = Outcome(0, 0, [], 0.0, False)
    if camp.stop is not None and stop_met(camp, store):
        out.stopped = True
        return out
    if not todo:
        return out
    if batch is None:
        batch = auto_batch(len(todo), len(client.scheduler_info().get("workers", {})))
    prepare(client, camp)
    spec = client.scatter(camp, broadcast=True, hash=False)
    batches = [todo[i:i + batch] for i in range(0, len(todo), batch)]
    token = uuid.uuid4().hex[:8]  # fresh keys: a resumed campaign never meets cancelled ones
    futs = {client.submit(run_batch, spec, b, key=f"elsync-{camp.name}-{b[0]}-{b[-1]}-{token}",
                          pure=False): b for b in batches}
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=camp.runs, initial=camp.runs - len(todo), unit="run", desc=camp.name,
                   file=sys.stderr, dynamic_ncols=True)
    try:
        for fut in as_completed(futs):
            try:
                rows = fut.result()
            except Exception as exc:  # noqa: BLE001 - a task lost for good (e.g. KilledWorker)
                log.warning("runs %s not stored: %s", futs[fut], exc)
                out.lost.extend(futs[fut])
                continue
            store.append(rows)
            out.stored += len(rows)
            out.failed += sum(r["status"] != "ok" for r in rows)
            if bar is not None:
                bar.set_postfix(done=store.count, failed=store.failed_count, refresh=False)
                bar.update(len(rows))
            if on_batch is not None:
                on_batch(out.stored)
            if camp.stop is not None and stop_met(camp, store):
                out.stopped = True
                client.cancel([f for f in futs if not f.done()])
                break
    except KeyboardInterrupt:
        out.interrupted = True
        client.cancel(list(futs))
    finally:
        if bar is not None:
            bar.close()
    out.wall_s = time.perf_counter() - t0
    return out


def execute_local(camp: Campaign, store: Store, batch: int | None = None,
                  progress: bool = True) -> Outcome:
    """:func:`execute` in this process (``--in-process``): the same runs and rows, no cluster;
    each batch (default 8 runs) is stored as it finishes."""
    todo = sorted(set(range(camp.runs)) - store.done_ids())
    t0 = time.perf_counter()
    out = Outcome(0, 0, [], 0.0, False)
    bar = _bar(camp, progress, camp.runs, camp.runs - len(todo))
    try:
        for i in range(0, len(todo), batch or 8):
            if camp.stop is not None and stop_met(camp, store):
                out.stopped = True
                break
            rows = run_batch(camp, todo[i:i + (batch or 8)])
            store.append(rows)
            out.stored += len(rows)
            out.failed += sum(r["status"] != "ok" for r in rows)
            if bar is not None:
                bar.update(len(rows))
    except KeyboardInterrupt:
        out.interrupted = True
    finally:
        if bar is not None:
            bar.close()
    out.wall_s = time.perf_counter() - t0
    return out


def _bar(camp: Campaign, progress: bool, total: int | None, initial: int = 0):
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="run", desc=camp.name, file=sys.stderr,
                dynamic_ncols=True)


def execute_rare(camp: Campaign, client: Client | None, store: Store, batch: int | None = None,
                 progress: bool = True, on_batch: Callable[[int], None] | None = None
                 ) -> tuple[Outcome, Any]:
    """Subset simulation of a rare-event campaign (runtime/campaign/rare.py): each step's
    points (level 0's samples, one Metropolis step of every chain) evaluated in parallel as
    Dask tasks of ``batch`` points (None: two tasks per worker, at most MAX_BATCH points) on
    ``client``'s workers, or in this process when ``client`` is None; every finished task's
    rows stored at once. Stored rows are replayed, not run again. Returns the outcome and the
    :class:`runtime.campaign.rare.Estimate` (None when interrupted or runs were lost)."""
    from .rare import Progress, dimension, drive, run_points

    t0 = time.perf_counter()
    out = Outcome(0, 0, [], 0.0, False)
    stored = {int(r["run_id"]): r for r in read_table(store.folder).to_dict("records")}
    bar = _bar(camp, progress, None, len(stored))
    token = uuid.uuid4().hex[:8]
    spec = None
    if client is not None:
        prepare(client, camp)
        spec = client.scatter(camp, broadcast=True, hash=False)

    def record(rows: list[dict]) -> list[dict]:
        store.append(rows)
        out.stored += len(rows)
        out.failed += sum(r["status"] != "ok" for r in rows)
        if bar is not None:
            bar.set_postfix(level=rows[0]["rare.level"], failed=store.failed_count,
                            refresh=False)
            bar.update(len(rows))
        if on_batch is not None:
            on_batch(out.stored)
        return rows

    def evaluate(items: list) -> Iterator[dict]:
        if client is None:
            for i in range(0, len(items), batch or 8):
                yield from record(run_points(camp, items[i:i + (batch or 8)]))
            return
        workers = max(1, len(client.scheduler_info().get("workers", {})))
        # a step's points are few (p0 n per chain step): two tasks per worker, not one point
        # per task (a task's scheduler and client cost, ~15-20 ms, is that of a short run)
        size = batch or max(1, min(MAX_BATCH, -(-len(items) // (2 * workers))))
        chunks = [items[i:i + size] for i in range(0, len(items), size)]
        futs = {client.submit(run_points, spec, ch, pure=False,
                              key=f"elsync-{camp.name}-rare-{ch[0][0]}-{ch[-1][0]}-{token}"): ch
                for ch in chunks}
        try:
            for fut in as_completed(futs):
                try:
                    rows = fut.result()
                except Exception as exc:  # noqa: BLE001 - a task lost for good
                    log.warning("runs %s not stored: %s", [i for i, _, _ in futs[fut]], exc)
                    out.lost.extend(i for i, _, _ in futs[fut])
                    continue
                yield from record(rows)
        except BaseException:
            client.cancel(list(futs))
            raise

    est = None
    try:
        est = drive(camp, dimension(camp), stored, evaluate, Progress(), str(store.folder))
    except KeyboardInterrupt:
        out.interrupted = True
    except StoreError:
        if not out.lost:
            raise
    finally:
        if bar is not None:
            bar.close()
    out.wall_s = time.perf_counter() - t0
    return out, est
