"""Scale-out, tested (issue 26): a campaign through ``--scheduler`` on a Dask scheduler and two
workers that are separate processes started with Dask's own command lines (``dask scheduler``,
``dask worker``), on 127.0.0.1. One worker is killed mid-campaign; every run id is stored exactly
once and the stored rows equal an in-process rerun of the same ids."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from elsync.runtime.campaign import spec
from elsync.runtime.campaign.evaluate import run_batch
from elsync.runtime.campaign.store import read_table

ROOT = Path(__file__).resolve().parents[1]
DASK = str(Path(sys.executable).parent / "dask")
CAMPAIGN = """
base = "paper_mu100"
runs = 48
seed = 5
[overrides.output]
t_final = 1.0
[dispersions."agents.inertia"]
dist = "uniform"
low = -0.2
high = 0.2
mode = "relative"
[criteria]
tau_c_ratio = 5.0
window = 0.5
"""


def _wait_file(path: Path, timeout: float = 60.0) -> dict:
    t0 = time.time()
    while time.time() - t0 < timeout:
        if path.is_file() and path.stat().st_size > 0:
            try:
                return json.loads(path.read_text())
            except ValueError:
                pass
        time.sleep(0.2)
    raise TimeoutError(path)


def _workers(info: Path, n: int, timeout: float = 60.0) -> None:
    from distributed import Client

    with Client(scheduler_file=str(info), timeout="30s") as c:
        c.wait_for_workers(n, timeout=timeout)


@pytest.mark.xdist_group("dask")
def test_a_campaign_on_separate_scheduler_and_workers_survives_a_lost_worker(
        tmp_path: Path) -> None:
    if not Path(DASK).is_file():
        pytest.skip("the dask command line is not installed")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    info = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port", "0",
                               "--no-dashboard", "--scheduler-file", str(info)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
                              start_new_session=True)]
    try:
        address = _wait_file(info)["address"]
        for name in ("w1", "w2"):
            procs.append(subprocess.Popen(
                [DASK, "worker", "--scheduler-file", str(info), "--nthreads", "1",
                 "--no-dashboard", "--name", name, "--no-nanny"],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
                start_new_session=True))
        _workers(info, 2)
        camp_file = tmp_path / "scaleout.toml"
        camp_file.write_text(CAMPAIGN)
        run = subprocess.Popen([sys.executable, "-m", "elsync", "campaign", "run",
                                str(camp_file), "--scheduler", address, "--root",
                                str(tmp_path / "out"), "--batch", "1", "--quiet"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env=env)
        parts = tmp_path / "out" / "scaleout" / "parts"
        t0 = time.time()
        while time.time() - t0 < 120 and len(list(parts.glob("part-*"))) < 8:
            if run.poll() is not None:
                raise AssertionError(f"the campaign ended early: {run.communicate()[1]}")
            time.sleep(0.1)
        assert len(list(parts.glob("part-*"))) >= 8, "the campaign did not start"
        os.killpg(procs[2].pid, signal.SIGKILL)  # worker w2, mid-campaign
        out, err = run.communicate(timeout=600)
        assert run.returncode == 0, err
    finally:
        for p in procs:
            try:
                os.killpg(p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            p.wait()
    df = read_table(tmp_path / "out" / "scaleout")
    assert sorted(df["run_id"]) == list(range(48)), "every run stored exactly once"
    camp = spec.load(str(camp_file))
    ids = [0, 17, 31, 47]
    ref = pd.DataFrame(run_batch(camp, ids)).set_index("run_id")
    got = df.set_index("run_id").loc[ids]
    for col in ("traj_xxh64", "status", "m.peak_tau_c_ratio", "pass"):
        assert list(got[col]) == list(ref[col]), col
