"""Issue 24: a run streamed to disk in chunks is the in-memory run, bit for bit, in bounded
memory; the state layout is the tree order the C runtime steps group by group."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from elsync.runtime import native
from elsync.runtime.api import to_dataset
from elsync.runtime.errors import OutputError, SimulationError, SizeLimitError
from elsync.runtime.scenario import load
from elsync.runtime.simulate import config, initial_state, layout, simulate, tree_order
from elsync.runtime.stream import block_samples, open_estimates, open_run, stream

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def run_pair(tmp_path_factory):
    # blocks of 0.37 s (37 samples) and estimates every 7th sample: neither divides the other
    sc = load("paper_mu1", {"output": {"t_final": 2.0, "chunk": 0.37, "estimates_every": 7}})
    out = tmp_path_factory.mktemp("s") / "run"
    return sc, simulate(sc), stream(sc, out, progress=False), out


def test_streamed_run_is_the_in_memory_run(run_pair) -> None:
    sc, res, summary, out = run_pair
    ds, est = open_run(out), open_estimates(out)
    lay = res.layout
    assert summary["block_samples"] == 37 and ds.sizes["time"] == res.t.size
    for k in range(len(lay.ids)):
        q, qd = res.agent_q(k)
        assert np.array_equal(ds.q.values[:, k], q) and np.array_equal(ds.qd.values[:, k], qd)
        for s in ("tau_ad", "tau_c", "tau", "u"):
            assert np.array_equal(ds[s].values[:, k], res.signal(s, k))
    assert np.array_equal(est.y.values, res.y[::7]) and np.array_equal(est.time, res.t[::7])
    assert np.array_equal(ds.peaks.values, res.peaks)
    mem = to_dataset(res)  # the error norms of runtime.metrics, bit for bit
    assert np.array_equal(ds.error_sync.values, mem.error_sync.values)
    assert np.array_equal(ds.error_ref.values, mem.error_ref.values)
    assert summary["stats"] == res.stats
    assert est.attrs["offsets"] == lay.off
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["stats"] == res.stats and doc["estimates_every"] == 7
    assert doc["agents"]["4"]["final_error"] == float(mem.error_sync.values[-1, 3])


def test_the_buffer_bounds_the_block() -> None:
    sc = load("paper_mu1", {"output": {"buffer_mb": 0.05}})
    lay = layout(sc)
    sig = 2 * lay.n + 4 * lay.n * len(lay.ids)
    per = block_samples(sc, lay.state_size, sig)
    assert 1 <= per and 3 * 8 * per * (lay.state_size + sig) <= 0.05 * 2 ** 20
    assert block_samples(load("paper_mu1"), lay.state_size, sig) == 100  # chunk 1 s / 0.01 s


def test_streaming_never_replaces_a_users_folder(tmp_path: Path) -> None:
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    sc = load("paper_mu1", {"output": {"t_final": 0.1}})
    with pytest.raises(OutputError):
        stream(sc, mine, progress=False)
    assert sorted(p.name for p in mine.iterdir()) == ["notes.txt"]
    assert [p.name for p in tmp_path.iterdir()] == ["mine"]  # no temp folder left behind


def test_cli_streams_and_refuses_with_exit_2(tmp_path: Path) -> None:
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "elsync", "simulate", "paper_mu1", "--stream", "--out", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert "streamed" in done.stdout and (out / "trajectories.zarr").is_dir()
    assert open_run(out).sizes["time"] == 6001
    user = tmp_path / "user"
    user.mkdir()
    (user / "x").write_text("")
    done = subprocess.run([*cmd[:-1], str(user)], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 2 and "Traceback" not in done.stderr


def test_in_memory_bound_names_streaming() -> None:
    sc = load("paper_mu1", {"output": {"t_final": 60.0, "dt": 2e-5}})
    with pytest.raises(SizeLimitError, match="--stream"):
        simulate(sc)


def test_layout_is_the_tree_order() -> None:
    sc = load("paper_mu1")  # ids 1, 2, 3 lead 4, 5, 6
    assert tree_order(sc) == [1, 4, 2, 5, 3, 6]
    lay = layout(sc)
    off = dict(zip(lay.ids, lay.off, strict=True))
    assert off[1] == 6 and off[4] == 6 + 6 + lay.est_len[0]  # follower 4 right after leader 1
    assert off[2] == off[4] + 6 + lay.est_len[3]


def test_the_runtime_refuses_offsets_out_of_tree_order() -> None:
    sc = load("paper_mu1")
    lib = native.load(sc.system.name, sc.system.folder)
    cfg = config(sc)
    off = cfg["off"].copy()
    off[[2, 4]] = off[[4, 2]]  # agents 2 and 4 swap blocks: sizes and tree order broken
    with pytest.raises(SimulationError, match="els_create"):
        native.Network(lib, {**cfg, "off": off})


def test_grouped_dopri_step_is_the_whole_network_step() -> None:
    """One DOPRI5 step of the C runtime (stepped group by group, stage vectors per group)
    equals, bit for bit, the same step formed in NumPy from whole-network evaluations (els_eval):
    the grouping changes no arithmetic."""
    sc = load("paper_mu100", {"integrator": {"h0": 1e-4}})
    lib = native.load(sc.system.name, sc.system.folder)
    net = native.Network(lib, config(sc))
    y0 = initial_state(sc)
    h = 1e-4
    A = [[1 / 5], [3 / 40, 9 / 40], [44 / 45, -56 / 15, 32 / 9],
         [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729],
         [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656]]
    C = [1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0]
    B = [35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84]
    k = [net.eval(0.0, y0)[0]]
    for s in range(5):
        if s == 0:
            yt = y0 + h * A[0][0] * k[0]
        else:
            acc = A[s][0] * k[0]
            for j in range(1, s + 1):
                acc = acc + A[s][j] * k[j]
            yt = y0 + h * acc
        k.append(net.eval(C[s] * h, yt)[0])
    acc = B[0] * k[0]
    for j in (2, 3, 4, 5):
        acc = acc + B[j] * k[j]
    y_np = y0 + h * acc
    y = y0.copy()
    Y, S = np.empty((1, y.size)), np.empty((1, net.signal_size))
    net.run(y, 0.0, np.array([h]), Y, S)
    assert net.stats()["accepted"] == 1 and net.stats()["rejected"] == 0
    assert np.array_equal(Y[0], y_np)
    net.close()
