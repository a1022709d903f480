"""Campaign analysis estimators (issue 26) on problems with known answers."""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

from elsync.runtime.campaign import analysis as A


def test_dkw_band_covers_the_true_cdf_at_its_level() -> None:
    """Uniform samples: sup |F_n - F| <= eps in at least 95 % of 2000 campaigns of 100 runs."""
    rng = np.random.default_rng(1)
    n, eps, hits = 100, A.dkw(100), 0
    for _ in range(2000):
        x = np.sort(rng.random(n))
        i = np.arange(1, n + 1)
        d = max(np.max(i / n - x), np.max(x - (i - 1) / n))
        hits += d <= eps
    assert hits / 2000 >= 0.95
    assert math.isclose(A.dkw(100), math.sqrt(math.log(40) / 200))


def test_graded_probabilities_and_their_band() -> None:
    v = np.linspace(0.1, 10.0, 100)
    rows = A.graded(v, [1.05, 1.55, 5.05], n=120)  # 20 runs did not complete: they count as fails
    assert [r.k for r in rows] == [10, 15, 50] and rows[0].n == 120
    for r in rows:
        assert r.band_lo <= r.lo <= r.p <= r.hi <= r.band_hi  # the band is the wider one
        assert math.isclose(r.band_hi - r.p, A.dkw(120)) or r.band_hi == 1.0


def test_stopping_rule() -> None:
    assert not A.stop_reached(5, 10, 0.1)
    assert A.stop_reached(500, 1000, 0.07)
    assert not A.stop_reached(0, 0, 1.0)


def test_sobol_indices_of_the_ishigami_function() -> None:
    """Ishigami (a=7, b=0.1) on [-pi, pi]^3: S1 = (0.314, 0.442, 0), ST = (0.558, 0.442, 0.244);
    the second input is a group of two columns of which only the first enters f."""
    def f(u: np.ndarray) -> np.ndarray:
        x = -math.pi + 2 * math.pi * u
        return np.sin(x[:, 0]) + 7 * np.sin(x[:, 1]) ** 2 + 0.1 * x[:, 3] ** 4 * np.sin(x[:, 0])

    res = A.sobol(f, {"x1": 1, "x2": 2, "x3": 1}, 2 ** 13, np.random.default_rng(3),
                  resamples=199)
    assert res.names == ("x1", "x2", "x3") and res.evaluations == 2 ** 13 * 5
    np.testing.assert_allclose(res.first, [0.314, 0.442, 0.0], atol=0.04)
    np.testing.assert_allclose(res.total, [0.558, 0.442, 0.244], atol=0.04)
    assert np.all(res.first_ci[:, 0] <= res.first_ci[:, 1])
    true_total = np.array([0.558, 0.442, 0.244])
    assert np.all(res.total_ci[:, 0] - 0.02 < true_total)
    assert np.all(true_total < res.total_ci[:, 1] + 0.02)


def test_subset_simulation_of_a_linear_limit_state() -> None:
    """g(u) = beta - sum(u) / sqrt(d), d = 10: P = Phi(-beta) = 1e-5 exactly; 20 estimates of
    about 5 000 evaluations each (brute force would need ~10^7 for the same spread)."""
    beta = -stats.norm.ppf(1e-5)
    d = 10

    def g(u: np.ndarray) -> np.ndarray:
        return beta - u.sum(axis=1) / math.sqrt(d)

    est = [A.subset_simulation(g, d, np.random.default_rng(s), n=1000) for s in range(20)]
    logs = np.log10([e.p for e in est])
    assert abs(np.mean(logs) + 5.0) < 0.15, logs
    assert all(4 <= e.levels <= 7 and e.evaluations < 7000 for e in est)
    assert 0.1 < np.mean([e.cov for e in est]) < 1.0


def test_subset_simulation_on_the_paper_scenario_agrees_with_brute_force(tmp_path) -> None:
    """P(peak |tau_c| > 2.3 tau_max) of 1 s paper_mu100 runs under dispersed inertias and
    initial angles: subset simulation (~400 runs) against brute force (400 runs)."""
    from elsync.runtime.campaign import rare, spec

    p = tmp_path / "rare.toml"
    p.write_text("""
base = "paper_mu100"
runs = 1
seed = 3
[overrides.output]
t_final = 1.0
[dispersions."agents.inertia"]
dist = "uniform"
low = -0.2
high = 0.2
mode = "relative"
[dispersions."agents.q0"]
dist = "normal"
std = 0.1
mode = "offset"
[criteria]
tau_c_ratio = 5.0
window = 0.5
""")
    camp = spec.load(str(p))
    bf = rare.brute(camp, "m.peak_tau_c_ratio", 2.3, 400)
    ss = rare.subset(camp, "m.peak_tau_c_ratio", 2.3, n=150, p0=0.2)
    assert ss.estimate is not None and ss.estimate.evaluations < 700
    p_bf = bf.k / bf.n
    lo, hi = A.wilson(bf.k, bf.n) if hasattr(A, "wilson") else (0.0, 1.0)
    # agreement within the two estimators' spreads (the subset CoV is a lower bound)
    spread = 3 * math.sqrt((ss.estimate.cov * ss.estimate.p) ** 2 +
                           p_bf * (1 - p_bf) / bf.n) + 0.01
    assert abs(ss.estimate.p - p_bf) <= spread, (ss.estimate, bf.k, bf.n, lo, hi)
    assert 0.005 < p_bf < 0.3, bf
