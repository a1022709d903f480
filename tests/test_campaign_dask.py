"""Campaigns on a real dask.distributed LocalCluster (2 worker processes, 127.0.0.1 only):
parallel equals serial bit for bit, a killed worker, interrupt and resume, no duplicate runs."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import dask
import pandas as pd
import psutil
import pytest
from dask.utils import parse_timedelta
from distributed import Client

from elsync.runtime.campaign import spec
from elsync.runtime.campaign.evaluate import run_batch
from elsync.runtime.campaign.execute import LOCAL_DASK_CONFIG, execute, local_cluster
from elsync.runtime.campaign.store import Store, read_table

SHORT = """
base = "paper_mu100"
runs = {runs}
seed = 11
[overrides.output]
t_final = 1.5
[sweep]
"integrator.rtol" = [1e-6, 1e-7]
[dispersions."agents.inertia"]
dist = "uniform"
low = -0.2
high = 0.2
mode = "relative"
[dispersions."agents.q0"]
dist = "normal"
std = 0.05
mode = "offset"
[dispersions."limits.mu"]
dist = "choice"
values = [1.0, 100.0]
per = "run"
[criteria]
tau_c_ratio = 5.0
rms_sync_error = 0.5
window = 0.5
no_saturation_after = 1.0
"""
VOLATILE = ["wall_s", "m.wall_s"]  # wall-clock times: the only columns allowed to differ


def campaign(tmp: Path, runs: int, name: str = "short") -> spec.Campaign:
    p = tmp / f"{name}.toml"
    p.write_text(SHORT.format(runs=runs))
    return spec.load(str(p))


def stable(df: pd.DataFrame) -> pd.DataFrame:
    return df.drop(columns=VOLATILE).reset_index(drop=True)


@pytest.fixture(scope="module")
def client():
    with local_cluster(2) as cluster, Client(cluster) as c:
        yield c


@pytest.fixture(scope="module")
def serial(tmp_path_factory) -> pd.DataFrame:
    """The reference: every run evaluated in this process, stored through the same Store."""
    tmp = tmp_path_factory.mktemp("serial")
    camp = campaign(tmp, 12)
    with Store(tmp / "out", camp) as st:
        for i in range(camp.runs):
            st.append(run_batch(camp, [i]))
        return st.compact()


def test_cluster_listens_on_loopback_only(client) -> None:
    info = client.scheduler_info()
    addrs = [client.scheduler.address, *info["workers"]]
    assert all(a.startswith("tls://127.0.0.1:") for a in addrs), addrs  # mutual TLS
    assert client.dashboard_link.startswith("http://127.0.0.1:")
    pids = [os.getpid(), *client.run(os.getpid).values()]
    for pid in pids:
        for conn in psutil.Process(pid).net_connections(kind="inet"):
            if conn.status == psutil.CONN_LISTEN:
                assert conn.laddr.ip == "127.0.0.1", (pid, conn)


def test_local_cluster_slows_dask_bookkeeping_on_every_process(client) -> None:
    """LOCAL_DASK_CONFIG is what the scheduler and the worker processes (started by their
    nannies) really run: no 10 ms profiler on the workers, slow ticks and system monitors."""
    tick_ms = 1000 * parse_timedelta(LOCAL_DASK_CONFIG["distributed.admin.tick.interval"])
    mon_ms = 1000 * parse_timedelta(LOCAL_DASK_CONFIG["distributed.admin.system-monitor.interval"])
    assert tick_ms > 1000 * parse_timedelta(dask.config.get("distributed.admin.tick.interval"))

    def periods(dask_worker=None, dask_scheduler=None) -> dict[str, float]:
        server = dask_worker or dask_scheduler
        return {k: pc.callback_time for k, pc in server.periodic_callbacks.items()}

    sched = client.run_on_scheduler(periods)
    assert (sched["tick"], sched["monitor"]) == (tick_ms, mon_ms), sched
    workers = client.run(periods)
    assert len(workers) == 2
    for addr, pcs in workers.items():
        assert "profile" not in pcs and "profile-cycle" not in pcs, (addr, sorted(pcs))
        assert (pcs["tick"], pcs["monitor"]) == (tick_ms, mon_ms), (addr, pcs)
    # glibc's trim threshold is not forced on the workers (each run's freed trajectory memory is
    # reused instead of faulted back in); numpy's thread pools stay at one thread
    env = client.run(lambda: {k: os.environ.get(k) for k in ("MALLOC_TRIM_THRESHOLD_",
                                                              "OPENBLAS_NUM_THREADS")})
    assert all(e == {"MALLOC_TRIM_THRESHOLD_": None, "OPENBLAS_NUM_THREADS": "1"}
               for e in env.values()), env


def test_two_workers_equal_serial_bit_for_bit(client, serial, tmp_path: Path) -> None:
    camp = campaign(tmp_path, 12)
    with Store(tmp_path / "out", camp) as st:
        out = execute(camp, client, st, batch=2, progress=False)
        df = st.compact()
    assert out.stored == 12 and not out.lost and not out.interrupted
    assert list(df["run_id"]) == list(range(12))
    assert (df["status"] == "ok").all(), df["error"].tolist()
    pd.testing.assert_frame_equal(stable(df), stable(serial), check_exact=True)
    # the dispersions and the sweep really vary the runs; the criteria really discriminate
    assert df["traj_xxh64"].nunique() == 12 and set(df["in.limits.mu"]) == {1.0, 100.0}
    assert 0 < df["pass.tau_c_ratio"].sum() < 12


def test_interrupt_and_resume_equals_uninterrupted(client, serial, tmp_path: Path) -> None:
    camp = campaign(tmp_path, 12)

    def stop(n: int) -> None:
        if n >= 4:
            raise KeyboardInterrupt

    with Store(tmp_path / "out", camp) as st:
        out = execute(camp, client, st, progress=False, on_batch=stop)
    assert out.interrupted and out.stored == 4
    parts = read_table(tmp_path / "out")
    assert len(parts) == 4
    with Store(tmp_path / "out", camp) as st:
        assert st.count == 4
        out2 = execute(camp, client, st, progress=False)
        df = st.compact()
    assert out2.stored == 8  # the 4 finished runs are not redone
    pd.testing.assert_frame_equal(stable(df), stable(serial), check_exact=True)
    # first N runs the same whatever N: extending to 14 keeps rows 0..11 and adds 2
    camp14 = camp.with_runs(14)
    with Store(tmp_path / "out", camp14) as st:
        out3 = execute(camp14, client, st, progress=False)
        df14 = st.compact()
    assert out3.stored == 2 and list(df14["run_id"]) == list(range(14))
    pd.testing.assert_frame_equal(stable(df14.iloc[:12]), stable(serial), check_exact=True)


def test_killed_worker_campaign_completes_each_run_once(client, serial, tmp_path: Path) -> None:
    camp = campaign(tmp_path, 12)
    killed = []

    def kill(n: int) -> None:
        if n >= 2 and not killed:
            busy = [(w, len(keys)) for w, keys in client.processing().items() if keys]
            if not busy:  # nothing in flight right now: try after the next batch
                return
            pid = client.run(os.getpid, workers=[busy[0][0]])[busy[0][0]]
            os.kill(pid, signal.SIGKILL)  # a worker with runs in flight dies
            killed.append((pid, busy[0][1]))

    with Store(tmp_path / "out", camp) as st:
        out = execute(camp, client, st, progress=False, on_batch=kill)
        df = st.compact()
    assert killed and killed[0][1] > 0 and not out.lost
    assert sorted(df["run_id"]) == list(range(12)) and df["run_id"].is_unique
    pd.testing.assert_frame_equal(stable(df), stable(serial), check_exact=True)
    client.wait_for_workers(2, timeout=600)  # the nanny restarted the killed worker


def test_sequential_stopping_ends_early_and_resumes_stopped(tmp_path: Path, client) -> None:
    """[stop] width: the campaign stops once the 95 % Wilson interval of P(criterion) over the
    run-id prefix stored is that narrow; a resumed campaign sees the rule met and runs nothing."""
    text = SHORT.format(runs=60) + '\n[stop]\nwidth = 0.35\ncriterion = "tau_c_ratio"\n'
    p = tmp_path / "stopping.toml"
    p.write_text(text)
    camp = spec.load(str(p))
    assert camp.stop == (0.35, "pass.tau_c_ratio")
    assert camp.digest() == campaign(tmp_path, 60).digest()  # [stop] decides how many, not what
    with Store(tmp_path / "out", camp) as store:
        out = execute(camp, client, store, batch=1, progress=False)
        k, n = store.headline()
        stored = store.count
    assert out.stopped and n < 60 and stored < 60, (n, stored)
    from elsync.runtime.campaign.analysis import stop_reached

    assert stop_reached(k, n, 0.35) and n <= stored
    with Store(tmp_path / "out", camp) as store:
        again = execute(camp, client, store, batch=1, progress=False)
        assert again.stopped and again.stored == 0 and store.count == stored


@pytest.mark.parametrize("table, item", [("width = 1.5", "stop.width"),
                                         ('width = 0.1\ncriterion = "nope"', "stop.criterion"),
                                         ("widht = 0.1", "stop")])
def test_stop_table_is_validated(tmp_path: Path, table: str, item: str) -> None:
    p = tmp_path / "bad.toml"
    p.write_text(SHORT.format(runs=4) + f"\n[stop]\n{table}\n")
    with pytest.raises(spec.CampaignError) as exc:
        spec.load(str(p))
    assert exc.value.item.startswith(item), exc.value.item
