"""runtime.campaign.evaluate: network-wide aggregates against their per-agent definitions."""

from __future__ import annotations

import numpy as np

from elsync.runtime.campaign.evaluate import aggregates
from elsync.runtime.metrics import errors, metrics
from elsync.runtime.scenario import load
from elsync.runtime.simulate import simulate


def test_aggregates_equal_their_per_agent_definitions() -> None:
    """Last saturated sample, RMS window, peaks: the vectorized aggregates equal the definition
    written per agent with Result.signal (a saturating mu = 100 run, so the saturation time is
    a real sample, not the -1 of 'never')."""
    res = simulate(load("paper_mu100", {"output": {"t_final": 4.0}}))
    m = metrics(res)
    got = aggregates(res, m, window=1.5)
    sc, lay = res.scenario, res.layout
    last_sat, rms = -1.0, 0.0
    win = res.t >= res.t[-1] - 1.5
    for k in range(len(lay.ids)):
        over = np.any(np.abs(res.signal("tau_c", k)) > sc.tau_max, axis=1)
        if over.any():
            last_sat = max(last_sat, float(res.t[np.flatnonzero(over)[-1]]))
        rms = max(rms, float(np.sqrt(np.mean(errors(res, k)[0][win] ** 2))))
    assert last_sat > 0.0
    assert got["m.last_saturated_t"] == last_sat
    assert got["m.max_rms_error"] == rms
    peak = max(a["max_abs_tau_c"] for a in m["agents"].values())
    assert got["m.peak_tau_c_ratio"] == peak / float(sc.tau_max.min()) > 1.0
    assert got["m.max_final_error"] == max(a["final_error"] for a in m["agents"].values())
