"""Rare-event campaigns (``[analysis] rare``, issue 26): the shipped campaign at a 1 s horizon
through ``elsync campaign run`` in this process and on a 2-worker local Dask cluster (the same
estimate and rows), interrupted and resumed (the same estimate, nothing run twice), the report's
estimate replayed from the stored rows, a rerun bit for bit, and every bad key refused naming
it."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from elsync.runtime.campaign import spec
from elsync.runtime.campaign.analysis import subset_simulation, subset_steps

SHIPPED = spec.CAMPAIGNS / "paper_mu100_rare.toml"
VOLATILE = ["wall_s", "m.wall_s"]


def short_text() -> str:
    """The shipped file at a 1 s horizon with the threshold lowered to 2.5 (at 1 s the peak
    rarely passes the shipped 5: the chains would need every level)."""
    text = SHIPPED.read_text()
    out = text.replace("t_final = 10.0", "t_final = 1.0").replace("threshold = 5.0",
                                                                   "threshold = 2.5")
    assert out.count("t_final = 1.0") == 1 and out.count("threshold = 2.5") == 1
    return out


def cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "elsync", "campaign", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=900, check=False)


LINE = re.compile(r"P\(m\.peak_tau_c_ratio > 2\.5\) = (\S+), CoV (\S+), (\d+) runs, (\d+) levels")


@pytest.fixture(scope="module")
def in_process(tmp_path_factory) -> dict:
    """``campaign run --in-process``: the reference (stdout line, report.json, rows)."""
    tmp = tmp_path_factory.mktemp("rare_inproc")
    (tmp / "rare1s.toml").write_text(short_text())
    p = cli("run", "rare1s.toml", "--in-process", "--quiet", cwd=tmp)
    assert p.returncode == 0, p.stderr
    folder = tmp / "out" / "campaigns" / "rare1s"
    return {"tmp": tmp, "folder": folder, "line": LINE.search(p.stdout),
            "json": json.loads((folder / "report.json").read_text()),
            "rows": pd.read_parquet(folder / "results.parquet")}


def _same_rows(a: pd.DataFrame, b: pd.DataFrame) -> None:
    pd.testing.assert_frame_equal(a.drop(columns=VOLATILE).reset_index(drop=True),
                                  b.drop(columns=VOLATILE).reset_index(drop=True))


def test_in_process_and_dask_give_the_same_estimate_and_rows(in_process, tmp_path) -> None:
    m = in_process["line"]
    assert m is not None
    p, cov, runs, levels = float(m[1]), float(m[2]), int(m[3]), int(m[4])
    assert 0 < p < 0.2 and cov > 0 and levels >= 1 and 100 <= runs <= 640
    rare = in_process["json"]["rare"]
    assert rare["reached"] and rare["runs"] == runs == len(in_process["rows"])
    assert f"{rare['p']:.4g}" == m[1]
    (tmp_path / "rare1s.toml").write_text(short_text())
    d = cli("run", "rare1s.toml", "--workers", "2", "--quiet", cwd=tmp_path)
    assert d.returncode == 0, d.stderr
    assert "Dask dashboard: http://127.0.0.1:" in d.stderr
    assert LINE.search(d.stdout)[0] == m[0]  # type: ignore[index]
    folder = tmp_path / "out" / "campaigns" / "rare1s"
    assert json.loads((folder / "report.json").read_text())["rare"] == rare
    _same_rows(in_process["rows"], pd.read_parquet(folder / "results.parquet"))
    # a second run replays the stored rows: nothing evaluated, no cluster, the same line
    again = cli("run", "rare1s.toml", "--quiet", "--no-report", cwd=tmp_path)
    assert again.returncode == 0 and "(0 now" in again.stderr, again.stderr
    assert "Dask dashboard" not in again.stderr and LINE.search(again.stdout)[0] == m[0]  # type: ignore[index]
    # report: P, CoV, runs, levels, from the stored rows alone
    r = cli("report", "rare1s.toml", cwd=tmp_path)
    assert r.returncode == 0 and LINE.search(r.stdout)[0] == m[0], r.stdout  # type: ignore[index]
    md = (folder / "report.md").read_text()
    assert "## Rare event (subset simulation)" in md and f"{rare['p']:.4g}" in md
    s = cli("status", "rare1s.toml", cwd=tmp_path)
    assert s.returncode == 0 and f"{runs} runs stored" in s.stdout


def test_interrupted_then_resumed_gives_the_same_estimate(in_process, tmp_path) -> None:
    from distributed import Client

    from elsync.runtime.campaign.execute import execute_rare, local_cluster
    from elsync.runtime.campaign.store import Store

    (tmp_path / "rare1s.toml").write_text(short_text())
    camp = spec.load(str(tmp_path / "rare1s.toml"))
    ref = in_process["json"]["rare"]
    folder = tmp_path / "out"

    def stop(stored: int) -> None:
        if stored >= 120:  # into level 1's chains
            raise KeyboardInterrupt

    with local_cluster(2) as cluster, Client(cluster) as client:
        with Store(folder, camp) as store:
            out, est = execute_rare(camp, client, store, progress=False, on_batch=stop)
            first = store.count
        assert out.interrupted and est is None and 120 <= first < ref["runs"]
        with Store(folder, camp) as store:
            out, est = execute_rare(camp, client, store, progress=False)
            df = store.compact()
    assert not out.interrupted and est is not None and out.stored == ref["runs"] - first
    assert est.as_dict() == {k: v for k, v in ref.items() if k != "level_rows"}
    assert list(df["run_id"]) == list(range(ref["runs"]))  # every run once, none twice
    _same_rows(in_process["rows"], df)


def test_a_rare_run_reruns_bit_for_bit(in_process) -> None:
    rows = in_process["rows"]
    k = int(rows.loc[rows["rare.level"] == 1, "run_id"].iloc[0])  # a chain's point
    r = cli("rerun", "rare1s.toml", str(k), "--no-figures", cwd=in_process["tmp"])
    assert r.returncode == 0 and "bit for bit" in r.stdout, r.stderr
    inputs = json.loads((in_process["folder"] / "runs" / str(k) / "inputs.json").read_text())
    row = rows[rows["run_id"] == k].iloc[0]
    assert inputs["inputs"]["in.agents.2.q0[0]"] == row["in.agents.2.q0[0]"]


def test_the_report_refuses_rows_of_other_draws(in_process, tmp_path) -> None:
    """A stored row whose U is not the one subset simulation asks for is a typed error."""
    from elsync.runtime.campaign.errors import StoreError
    from elsync.runtime.campaign.rare import replay

    camp = spec.load(str(in_process["tmp"] / "rare1s.toml"), read_only=True)
    df = in_process["rows"].copy()
    df.loc[df["run_id"] == 3, "rare.u[0]"] += 1e-12
    with pytest.raises(StoreError, match="run 3 is stored with other draws"):
        replay(camp, df)
    with pytest.raises(StoreError, match="is not stored"):
        replay(camp, in_process["rows"].iloc[:150])


def test_shipped_rare_campaign_loads() -> None:
    c = spec.load("paper_mu100_rare", read_only=True)
    assert c.rare == spec.Rare("peak_tau_c_ratio", 5.0, 0.1, 100, 6, 1.0)
    assert c.runs == c.rare.budget() == 100 + 6 * 9 * 10 and not c.sweep
    raw = tomllib.loads(SHIPPED.read_text())
    raw["analysis"]["rare"]["threshold"] = 4.0
    other = spec.from_dict(raw, "paper_mu100_rare", spec.CAMPAIGNS, read_only=True)
    assert other.digest() != c.digest()  # the estimate's keys decide its runs
    with pytest.raises(spec.CampaignError, match="decided by subset simulation"):
        c.with_runs(10)


def _rare_raw(**changes) -> dict:
    raw = tomllib.loads(SHIPPED.read_text())
    for key, value in changes.items():
        if key.startswith("rare."):
            if value is None:
                raw["analysis"]["rare"].pop(key[5:])
            else:
                raw["analysis"]["rare"][key[5:]] = value
        elif value is None:
            raw.pop(key)
        else:
            raw[key] = value
    return raw


@pytest.mark.parametrize(("changes", "item", "says"), [
    ({"rare.metrc": "peak_tau_c_ratio"}, "analysis.rare.metrc", "unknown key"),
    ({"rare.metric": "peak_tau_c"}, "analysis.rare.metric", "peak_tau_c_ratio"),
    ({"rare.metric": None}, "analysis.rare.metric", "expected one of"),
    ({"rare.threshold": None}, "analysis.rare.threshold", "required"),
    ({"rare.threshold": "high"}, "analysis.rare.threshold", "finite number"),
    ({"rare.threshold": float("nan")}, "analysis.rare.threshold", "finite number"),
    ({"rare.p0": 0.7}, "analysis.rare.p0", "(0, 0.5]"),
    ({"rare.p0": 0.0}, "analysis.rare.p0", "(0, 0.5]"),
    ({"rare.p0": 0.123}, "analysis.rare.p0", "whole number of chains"),
    ({"rare.p0": 0.01}, "analysis.rare.p0", ">= 2"),
    ({"rare.n": 5}, "analysis.rare.n", "[10, 100000]"),
    ({"rare.n": 100.0}, "analysis.rare.n", "an integer"),
    ({"rare.n": True}, "analysis.rare.n", "an integer"),
    ({"rare.max_levels": 0}, "analysis.rare.max_levels", "[1, 30]"),
    ({"rare.max_levels": 31}, "analysis.rare.max_levels", "[1, 30]"),
    ({"rare.spread": -1.0}, "analysis.rare.spread", "(0, 10]"),
    ({"runs": 100}, "runs", "leave runs out"),
    ({"stop": {"width": 0.1}}, "stop", "not for a rare-event campaign"),
    ({"sweep": {"integrator.rtol": [1e-6, 1e-7]}}, "analysis.rare", "no sweep"),
    ({"dispersions": None}, "analysis.rare", "needs dispersions"),
    ({"analysis": {"rare": {"metric": "peak_tau_c_ratio", "threshold": 2.0}, "sobol": True}},
     "analysis.sobol", "not both"),
    ({"analysis": {"rare": "peak"}}, "analysis.rare", "expected a table"),
])
def test_bad_rare_keys_are_refused_naming_the_key(changes, item, says) -> None:
    raw = _rare_raw(**changes)
    with pytest.raises(spec.CampaignError) as exc:
        spec.from_dict(raw, "bad", spec.CAMPAIGNS, read_only=True)
    assert exc.value.item == item and says in str(exc.value), str(exc.value)


def test_bad_rare_key_from_the_cli_is_exit_2_without_traceback(tmp_path: Path) -> None:
    (tmp_path / "bad.toml").write_text(short_text().replace("p0 = 0.1", "p0 = 0.9"))
    p = cli("run", "bad.toml", "--quiet", cwd=tmp_path)
    assert p.returncode == 2 and "analysis.rare.p0" in p.stderr and "Traceback" not in p.stderr
    assert not (tmp_path / "out").exists()


def test_the_coroutine_is_the_in_process_estimator() -> None:
    """subset_steps driven by hand (rows in parallel batches, in any order within a step)
    gives subset_simulation's estimate; an unmoved chain is not evaluated again."""
    def g(u: np.ndarray) -> np.ndarray:
        return 3.0 - u.sum(axis=1) / np.sqrt(u.shape[1])

    ref = subset_simulation(g, 6, np.random.default_rng(7), n=200, p0=0.1)
    steps = subset_steps(6, np.random.default_rng(7), n=200, p0=0.1)
    asked = 0
    try:
        _, rows = next(steps)
        while True:
            asked += len(rows)
            idx = np.arange(len(rows))[::-1]  # evaluated in reverse, put back in order
            y = np.empty(len(rows))
            y[idx] = g(rows[idx])
            _, rows = steps.send(y)
    except StopIteration as stop:
        est = stop.value
    assert est == ref and asked == ref.evaluations
    assert 1e-3 / 3 < est.p < 3e-3  # Phi(-3) = 1.35e-3
