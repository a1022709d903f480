"""The paper's Section 5 claims on the shipped scenarios, full 60 s (about 0.4 s each):
paper_mu1 / paper_mu100 use the paper's full estimates, paper_mu100_masked Remark 7's masks.

Synchronization threshold: every agent's RMS synchronization error over the last 10 s and its
final error to the unhedged reference are below SYNC = 1e-2 (the initial errors are 0.2-0.7).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from elsync.runtime.metrics import metrics
from elsync.runtime.scenario import load
from elsync.runtime.simulate import simulate

SYNC = 1e-2
ROOT = Path(__file__).resolve().parents[1]
KEYS = {"tool", "scenario", "system", "structure", "unproved_checks", "unphysical_agents",
        "integrator", "mu",
        "t_final", "window_s",
        "wall_s", "estimates_bounded", "agents"}
AGENT_KEYS = {"role", "predecessor", "max_abs_tau_c", "max_abs_tau", "max_abs_plant_input",
              "saturated_fraction", "final_error", "rms_error_last_10s", "rms_error_window",
              "final_error_to_reference"}


@pytest.fixture(scope="module")
def runs() -> dict[str, dict]:
    return {name: metrics(simulate(load(name)))
            for name in ("paper_mu1", "paper_mu100", "paper_mu100_masked")}


def _synchronized(m: dict) -> None:
    assert m["t_final"] == pytest.approx(60.0)
    assert m["estimates_bounded"]
    for aid, a in m["agents"].items():
        assert a["rms_error_last_10s"] < SYNC, aid
        assert a["final_error"] < SYNC, aid
        assert a["final_error_to_reference"] < SYNC, aid


def test_mu1_commanded_exceeds_applied_stays_within(runs) -> None:
    m = runs["paper_mu1"]
    assert max(a["max_abs_tau_c"] for a in m["agents"].values()) > 1.0
    assert all(a["max_abs_tau"] <= 1.0 + 1e-12 for a in m["agents"].values())
    _synchronized(m)


def test_mu100_commanded_close_to_limit(runs) -> None:
    m1, m100 = runs["paper_mu1"], runs["paper_mu100"]
    assert all(a["max_abs_tau"] <= 1.0 + 1e-12 for a in m100["agents"].values())
    # The paper says the inputs stay within the limit. With its full estimates they nearly do
    # (peak 1.3 tau_max, docs/runtime.md); (18) keeps tau_c <= tau_max only while
    # |tau_ad| <= tau_max + mu delta = 11. What holds in every case: a much smaller overshoot
    # than mu = 1, and less time saturated.
    peak1 = max(a["max_abs_tau_c"] for a in m1["agents"].values())
    peak100 = max(a["max_abs_tau_c"] for a in m100["agents"].values())
    assert peak100 < peak1 / 10
    for aid, a in m100["agents"].items():
        assert a["saturated_fraction"] <= m1["agents"][aid]["saturated_fraction"] + 1e-12
    _synchronized(m100)


def test_structures_named_and_mu100_claim_per_structure(runs) -> None:
    """Full estimates (the paper's): the mu = 100 command stays within 2 tau_max (1.3x with the
    shipped integrator); Remark 7's masks: leader 2's command reaches > 10 tau_max. Both
    synchronize. (docs/runtime.md: the integrator ensemble behind these numbers.)"""
    assert runs["paper_mu1"]["structure"] == runs["paper_mu100"]["structure"] == "full"
    assert runs["paper_mu100_masked"]["structure"] == "masked"
    full = max(a["max_abs_tau_c"] for a in runs["paper_mu100"]["agents"].values())
    masked = max(a["max_abs_tau_c"] for a in runs["paper_mu100_masked"]["agents"].values())
    assert full <= 2.0 and masked > 10.0
    _synchronized(runs["paper_mu100_masked"])


def test_metrics_keys(runs) -> None:
    for m in runs.values():
        assert set(m) == KEYS
        assert set(m["agents"]) == {"1", "2", "3", "4", "5", "6"}
        assert m["tool"] == "elsync.runtime" and m["system"] == "spacecraft"
        assert m["integrator"].startswith("Dormand-Prince")
        for a in m["agents"].values():
            assert set(a) == AGENT_KEYS
        assert {a["role"] for a in m["agents"].values()} == {"leader", "follower"}


def test_cli_writes_outputs(tmp_path: Path) -> None:
    out = tmp_path / "mu1"
    proc = subprocess.run([sys.executable, "-m", "elsync", "simulate", "paper_mu1", "--quiet",
                           "--out", str(out)], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    for f in ("states.png", "inputs_leaders.png", "inputs_followers.png", "errors.png",
              "trajectories.npz", "metrics.json"):
        assert (out / f).is_file(), f
    assert set(json.loads((out / "metrics.json").read_text())) == KEYS
    listing = subprocess.run([sys.executable, "-m", "elsync", "scenarios"], cwd=ROOT,
                             capture_output=True, text=True, check=True).stdout.split()
    assert {"paper_mu1", "paper_mu100"} <= set(listing)
