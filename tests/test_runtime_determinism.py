"""Determinism: two runs are bit-identical, and the chunking does not change the result."""

from __future__ import annotations

import numpy as np

from elsync.runtime.scenario import load
from elsync.runtime.simulate import simulate


def test_two_runs_bit_identical() -> None:
    sc = load("paper_mu1", {"output": {"t_final": 5.0}})
    a, b = simulate(sc), simulate(sc)
    assert a.y.tobytes() == b.y.tobytes() and a.sig.tobytes() == b.sig.tobytes()
    assert a.peaks.tobytes() == b.peaks.tobytes() and a.stats == b.stats


def test_chunk_size_does_not_matter() -> None:
    a = simulate(load("paper_mu1", {"output": {"t_final": 3.0, "chunk": 0.05}}))
    b = simulate(load("paper_mu1", {"output": {"t_final": 3.0, "chunk": 3.0}}))
    assert np.array_equal(a.y, b.y) and np.array_equal(a.peaks, b.peaks)


def test_unchecked_fast_path_equals_checked_api_bit_for_bit() -> None:
    """The inner loop's unchecked fused kernels give the same bits as the checked public API."""
    sc = load("paper_mu1", {"output": {"t_final": 3.0}})
    a, b = simulate(sc), simulate(sc, checked=True)
    assert a.y.tobytes() == b.y.tobytes() and a.sig.tobytes() == b.sig.tobytes()
    assert a.peaks.tobytes() == b.peaks.tobytes() and a.stats == b.stats
