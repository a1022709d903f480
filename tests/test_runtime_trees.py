"""Deep trees (followers of followers), several children, injection on/off: C vs NumPy oracle."""

from __future__ import annotations

import numpy as np
import pytest

from elsync.runtime.oracle import simulate_oracle
from elsync.runtime.simulate import simulate
from elsync.runtime.synthetic import paper_like


def test_tree_shape() -> None:
    sc = paper_like(14, depth_chain=True)
    preds = {a.id: a.pred for a in sc.agents}
    depth = {0: 0}
    for aid in sc.order:
        depth[aid] = depth[preds[aid]] + 1
    assert max(depth.values()) >= 3
    kids = [sum(1 for p in preds.values() if p == a) for a in preds]
    assert max(kids) >= 2


@pytest.mark.parametrize("inject", [True, False])
def test_deep_tree_matches_oracle(inject: bool) -> None:
    sc = paper_like(14, depth_chain=True, t_final=0.1)
    sc.inject, sc.method, sc.dt = inject, "rk4", 1e-4
    res = simulate(sc)
    _, Y, _, _ = simulate_oracle(sc)
    assert np.abs(res.y - Y).max() < 1e-8
    assert np.all(np.isfinite(res.y))
