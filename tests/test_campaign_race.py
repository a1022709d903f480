"""Locks before deletes (issue 21): ``campaign run --fresh`` against a running campaign is
refused, naming the process that holds the folder, and leaves the running campaign's results
whole; rows of another version are never summarised (real processes, real folders)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd

from elsync.derive.publish import checkpoint, locks
from elsync.runtime.campaign.store import DIGEST

CAMP = """
base = "paper_mu1"
runs = {runs}
seed = {seed}
[overrides.output]
t_final = 2.0
[dispersions."agents.inertia"]
dist = "uniform"
low = -0.2
high = 0.2
mode = "relative"
[criteria]
rms_sync_error = 1.0
window = 0.5
"""


def _cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "elsync", "campaign", *args]


def _stopped(pid: int) -> bool:
    """True when process ``pid`` is stopped (SIGSTOP: state T in /proc)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "T"
    except (OSError, IndexError):
        return False


def test_fresh_against_a_running_campaign_is_refused(tmp_path: Path) -> None:
    (tmp_path / "c.toml").write_text(CAMP.format(runs=60, seed=1))
    # the first run stops itself right after storing its first rows (lock held): no race with
    # a loaded machine finishing it before the second one starts
    env = {**os.environ, checkpoint.VARIABLE: "campaign:stored"}
    first = subprocess.Popen(_cmd("run", "c.toml", "--workers", "1", "--quiet"), cwd=tmp_path,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    folder = tmp_path / "out" / "campaigns" / "c"
    deadline = time.monotonic() + 300
    while not _stopped(first.pid):  # it is running, stored rows and stopped itself there
        assert first.poll() is None, first.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.1)
    assert list((folder / "parts").glob("part-*.parquet"))
    assert f"{first.pid}" in locks.holder(folder)
    # the same campaign with another seed and --fresh, while the first one runs
    (tmp_path / "c.toml").write_text(CAMP.format(runs=60, seed=2))
    second = subprocess.run(_cmd("run", "c.toml", "--workers", "1", "--quiet", "--fresh"),
                            cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert second.returncode == 2, second.stderr
    assert f"in use by process {first.pid}" in second.stderr
    assert "Traceback" not in second.stderr
    os.kill(first.pid, signal.SIGCONT)  # the first goes on (a stop point fires once per process)
    out, err = first.communicate(timeout=600)
    assert first.returncode == 0, err
    df = pd.read_parquet(folder / "results.parquet")
    assert list(df["run_id"]) == list(range(60)) and df[DIGEST].nunique() == 1
    # status of the file as it is now (seed 2): another version, said so, not merged
    status = subprocess.run(_cmd("status", "c.toml"), cwd=tmp_path, capture_output=True,
                            text=True, timeout=300)
    assert status.returncode == 0 and "another version" in status.stdout
    # the original file again: 60 of its own rows
    (tmp_path / "c.toml").write_text(CAMP.format(runs=60, seed=1))
    status = subprocess.run(_cmd("status", "c.toml"), cwd=tmp_path, capture_output=True,
                            text=True, timeout=300)
    assert status.returncode == 0 and "60 runs stored of 60 requested" in status.stdout
    assert not locks.lock_path(folder).exists()  # released with its holder


def test_status_refuses_rows_of_another_version(tmp_path: Path) -> None:
    (tmp_path / "c.toml").write_text(CAMP.format(runs=3, seed=1))
    run = subprocess.run(_cmd("run", "c.toml", "--workers", "1", "--quiet"), cwd=tmp_path,
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    folder = tmp_path / "out" / "campaigns" / "c"
    df = pd.read_parquet(folder / "results.parquet")
    df.loc[1, DIGEST] = "0" * 64  # a row written by another version (the old race)
    df.to_parquet(folder / "results.parquet", index=False)
    status = subprocess.run(_cmd("status", "c.toml"), cwd=tmp_path, capture_output=True,
                            text=True, timeout=300)
    assert status.returncode == 2 and "1 of its 3 rows were stored by another version" in \
        status.stderr


def test_fresh_removes_only_what_the_campaign_wrote(tmp_path: Path) -> None:
    (tmp_path / "c.toml").write_text(CAMP.format(runs=2, seed=1))
    run = subprocess.run(_cmd("run", "c.toml", "--workers", "1", "--quiet"), cwd=tmp_path,
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    folder = tmp_path / "out" / "campaigns" / "c"
    (folder / "notes.md").write_text("my analysis")
    (folder / "plots").mkdir()
    (folder / "plots" / "mine.png").write_bytes(b"png")
    (tmp_path / "c.toml").write_text(CAMP.format(runs=3, seed=2))
    again = subprocess.run(_cmd("run", "c.toml", "--workers", "1", "--quiet", "--fresh"),
                           cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr
    assert (folder / "notes.md").read_text() == "my analysis"
    assert (folder / "plots" / "mine.png").read_bytes() == b"png"
    assert len(pd.read_parquet(folder / "results.parquet")) == 3
