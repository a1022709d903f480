"""``python -m runtime campaign`` end to end (real processes): run, status, rerun bit for bit,
report, refusal to touch unmarked folders, typed errors with exit 2, quoted make variables."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from elsync.runtime.campaign.cli import main

ROOT = Path(__file__).resolve().parents[1]
CAMP = """
base = "paper_mu1"
runs = 5
seed = 5
[overrides.output]
t_final = 1.0
[dispersions."agents.inertia"]
dist = "uniform"
low = -0.2
high = 0.2
mode = "relative"
[dispersions."limits.tau_max"]
dist = "uniform"
low = 0.5
high = 1.0
per = "run"
[dispersions."limits.delta"]
dist = "uniform"
low = 0.4
high = 0.95
per = "run"
[criteria]
rms_sync_error = 1.0
window = 0.5
"""


def cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "elsync", "campaign", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=900, check=False)


@pytest.mark.parametrize("cmd", [[], ["run"], ["status"], ["rerun"], ["report"]])
def test_help(cmd: list[str], capsys) -> None:
    with pytest.raises(SystemExit) as ex:
        main([*cmd, "--help"])
    assert ex.value.code == 0
    assert "CAMPAIGN" in capsys.readouterr().out or not cmd


def test_run_status_rerun_report(tmp_path: Path) -> None:
    (tmp_path / "c.toml").write_text(CAMP)
    p = cli("run", "c.toml", "--workers", "1", "--quiet", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "Dask dashboard: http://127.0.0.1:" in p.stderr
    folder = tmp_path / "out" / "campaigns" / "c"
    df = pd.read_parquet(folder / "results.parquet")
    assert list(df["run_id"]) == list(range(5))
    # each dispersion is valid over its support, but a draw with delta >= tau_max is an invalid
    # scenario: recorded as that run's status, not a crash
    worse = df["in.limits.delta"] >= df["in.limits.tau_max"]
    bad = df[worse]
    assert len(bad) and (bad["status"] == "invalid").all() and not bad["pass"].any()
    assert "limits.delta" in bad["error"].iloc[0]
    assert (df.loc[~worse, "status"] == "ok").all() and (df["status"] == "ok").any()
    md = (folder / "report.md").read_text()
    for png in ("cdf.png", "histograms.png", "pass_rates.png"):
        assert f"({png})" in md and (folder / png).stat().st_size > 1000
    assert "Wilson" in md
    s = cli("status", "c.toml", cwd=tmp_path)
    assert s.returncode == 0 and "5 runs stored" in s.stdout and "invalid" in s.stdout
    good = int(df.loc[df["status"] == "ok", "run_id"].iloc[0])
    r = cli("rerun", "c.toml", str(good), cwd=tmp_path)
    assert r.returncode == 0 and "bit for bit" in r.stdout, r.stderr
    run = folder / "runs" / str(good)
    for f in ("metrics.json", "trajectories.npz", "states.png", "errors.png", "inputs.json"):
        assert (run / f).is_file()
    m = json.loads((run / "metrics.json").read_text())
    row = df[df["run_id"] == good].iloc[0]
    assert m["agents"]["2"]["max_abs_tau_c"] == row["m.agents.2.max_abs_tau_c"]  # same bits
    npz = np.load(run / "trajectories.npz")
    assert np.array_equal(npz["est_2"][-1], npz["est_2"][-1]) and npz["y"].shape[0] == 101
    inputs = json.loads((run / "inputs.json").read_text())
    assert inputs["seed"] == int(row["seed"])
    assert inputs["inputs"]["in.agents.2.inertia[1]"] == row["in.agents.2.inertia[1]"]
    # a second run resumes: nothing to do, nothing duplicated
    p2 = cli("run", "c.toml", "--workers", "1", "--quiet", "--no-report", cwd=tmp_path)
    assert p2.returncode == 0 and "(0 now" in p2.stderr
    assert len(pd.read_parquet(folder / "results.parquet")) == 5
    # an edited campaign refuses the old results unless --fresh
    (tmp_path / "c.toml").write_text(CAMP.replace("seed = 5", "seed = 6"))
    p3 = cli("run", "c.toml", "--workers", "1", "--quiet", cwd=tmp_path)
    assert p3.returncode == 2 and "--fresh" in p3.stderr and "Traceback" not in p3.stderr


def test_bad_input_exit_2_no_traceback_and_unmarked_folder_untouched(tmp_path: Path) -> None:
    (tmp_path / "bad.toml").write_text(CAMP.replace('dist = "uniform"', 'dist = "cauchy"'))
    p = cli("run", "bad.toml", cwd=tmp_path)
    assert p.returncode == 2 and "dispersions.agents.inertia.dist" in p.stderr
    assert "Traceback" not in p.stderr
    p = cli("run", "no_such_campaign", cwd=tmp_path)
    assert p.returncode == 2 and "paper_mu1_dispersions" in p.stderr
    user = tmp_path / "mine" / "c"
    user.mkdir(parents=True)
    (user / "notes.txt").write_text("keep me")
    (tmp_path / "c.toml").write_text(CAMP)
    p = cli("run", "c.toml", "--root", str(tmp_path / "mine"), "--fresh", cwd=tmp_path)
    assert p.returncode == 2 and "not an elsync campaign folder" in p.stderr
    assert (user / "notes.txt").read_text() == "keep me" and sorted(user.iterdir()) == [
        user / "notes.txt"]
    p = cli("rerun", "c.toml", "0", cwd=tmp_path)
    assert p.returncode == 2 and "no stored results" in p.stderr


def test_make_variables_are_quoted(tmp_path: Path) -> None:
    def make(*var: str) -> subprocess.CompletedProcess:
        return subprocess.run(["make", "-s", "--no-print-directory", "-C", str(ROOT),
                               "campaign", *var], capture_output=True, text=True, timeout=900,
                              check=False)

    p = make("CAMPAIGN=x; echo INJECTED")
    assert p.returncode != 0 and "unknown campaign 'x; echo INJECTED'" in p.stderr
    assert "INJECTED" not in (p.stdout + p.stderr).splitlines()
    p = make("CAMPAIGN=x'; echo INJECTED; '", "RUNS=2; echo INJECTED")
    assert p.returncode != 0 and "INJECTED" not in (p.stdout + p.stderr).splitlines()
    assert "invalid int value: '2; echo INJECTED'" in p.stderr
    assert not list(ROOT.glob("out/campaigns/x*"))


@pytest.mark.parametrize(("args", "says"), [
    (["--scheduler", "garbage address"], "expected tcp://HOST:PORT"),
    (["--scheduler", "inproc://x"], "expected tcp://HOST:PORT"),
    (["--scheduler", "tls://"], "expected tcp://HOST:PORT"),
    (["--scheduler", "tcp://127.0.0.1:99999"], "expected tcp://HOST:PORT"),
    (["--workers", "100000"], "--workers: at most"),
    (["--runs", "10000000"], "runs: an integer in [1, 1000000]"),
])
def test_bounds_and_scheduler_addresses_are_typed_errors(tmp_path: Path, args, says) -> None:
    (tmp_path / "c.toml").write_text(CAMP)
    p = cli("run", "c.toml", "--quiet", *args, cwd=tmp_path)
    assert p.returncode == 2 and says in p.stderr, p.stderr
    assert "Traceback" not in p.stderr and not (tmp_path / "out").exists()


def test_in_process_run_stores_the_rows_a_cluster_would(tmp_path: Path) -> None:
    """``campaign run --in-process``: no cluster, the same rows as evaluate.run_batch."""
    from elsync.runtime.campaign import spec
    from elsync.runtime.campaign.evaluate import run_batch

    (tmp_path / "c.toml").write_text(CAMP.replace("runs = 5", "runs = 3"))
    p = cli("run", "c.toml", "--in-process", "--quiet", "--no-report", cwd=tmp_path)
    assert p.returncode == 0 and "Dask dashboard" not in p.stderr, p.stderr
    assert "(in this process)" in p.stderr
    df = pd.read_parquet(tmp_path / "out" / "campaigns" / "c" / "results.parquet")
    ref = pd.DataFrame(run_batch(spec.load(str(tmp_path / "c.toml")), [0, 1, 2]))
    for col in ("run_id", "seed", "status", "traj_xxh64", "m.peak_tau_c_ratio"):
        assert list(df[col].astype(str)) == list(ref[col].astype(str)), col
    p = cli("run", "c.toml", "--in-process", "--scheduler", "tcp://127.0.0.1:8786",
            cwd=tmp_path)
    assert p.returncode == 2 and "--in-process" in p.stderr
