"""The numba peer of the benchmarks (benchmarks/peer_numba.py) is the same closed loop as the
runtime: an independent implementation from the equation spec, checked before it is timed."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("numba")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.bench_peer import AGREE, agreement  # noqa: E402
from benchmarks.peer_numba import Peer  # noqa: E402
from elsync.runtime.scenario import load  # noqa: E402
from elsync.runtime.simulate import simulate  # noqa: E402


@pytest.fixture(scope="module")
def paper() -> tuple:
    sc = load("paper_mu1", {"output": {"t_final": 4.0}})
    return sc, simulate(sc)


def test_peer_matches_the_runtime(paper) -> None:
    sc, res = paper
    _, Y, st = Peer(sc).run()
    assert Y.shape == res.y.shape
    assert agreement(Y, res.y) < 1e-4
    # the same tableau and step control: the same step sequence to within a few steps
    assert abs(st["accepted"] - res.stats["accepted"]) <= 0.01 * res.stats["accepted"]


def test_a_wrong_peer_is_refused(paper) -> None:
    """The benchmark's agreement gate can fail: a peer with one agent's inertia off by 10 %."""
    sc, res = paper
    peer = Peer(sc)
    peer.J = peer.J.copy()
    peer.J[3] *= 1.1
    _, Y, _ = peer.run()
    assert agreement(Y, res.y) > AGREE
    assert np.isfinite(Y).all()
