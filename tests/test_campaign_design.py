"""Designed campaigns (issue 26): a Saltelli design over the dispersions gives Sobol indices of
the dispersed quantities; the design's structure is checked on the recorded inputs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from elsync.runtime.campaign import design, spec
from elsync.runtime.campaign.dispersion import group_sizes, realize
from elsync.runtime.campaign.evaluate import run_batch
from elsync.runtime.campaign.report import write_report
from elsync.runtime.campaign.store import Store

DESIGNED = """
base = "paper_mu100"
seed = 9
[overrides.output]
t_final = 1.0
[analysis]
sobol = true
n = {n}
[dispersions."agents.inertia"]
dist = "uniform"
low = -0.2
high = 0.2
mode = "relative"
[dispersions."agents.q0"]
dist = "normal"
std = 0.05
mode = "offset"
[dispersions."limits.mu"]
dist = "choice"
values = [1.0, 100.0]
per = "run"
[criteria]
tau_c_ratio = 5.0
window = 0.5
"""


def _camp(tmp: Path, n: int = 8, extra: str = "") -> spec.Campaign:
    p = tmp / "designed.toml"
    p.write_text(DESIGNED.format(n=n) + extra)
    return spec.load(str(p))


def test_uniforms_enter_through_inverse_cdfs() -> None:
    u = np.array([0.25, 0.5, 0.975, 0.1, 0.6])
    src = design.UniformSource(u)
    np.testing.assert_allclose(src.uniform(-1.0, 3.0, 2), [0.0, 1.0])
    np.testing.assert_allclose(src.normal(1.0, 2.0, 1), [1.0 + 2.0 * stats.norm.ppf(0.975)])
    assert list(src.choice(2, 2, [0.5, 0.5])) == [0, 1]
    with pytest.raises(IndexError):
        src.uniform(0, 1, 1)


def test_the_design_is_a_b_and_ab_per_dispersion(tmp_path: Path) -> None:
    camp = _camp(tmp_path)
    sizes = group_sizes(camp)
    assert camp.runs == 8 * (3 + 2) and sizes[2] == 1 and sizes[0] == 6 * 3  # 6 agents x 3
    inputs = {i: realize(camp, i)[1] for i in range(camp.runs)}
    groups = [[k for k in inputs[0] if k.startswith(p)] for p in
              ("in.agents.", "in.agents.", "in.limits.mu")]
    groups[0] = [k for k in groups[0] if ".inertia" in k]
    groups[1] = [k for k in groups[1] if ".q0" in k]
    for r in range(8):
        a, b = inputs[r], inputs[8 + r]
        for g in range(len(groups)):
            ab = inputs[(2 + g) * 8 + r]
            for h, other in enumerate(groups):
                src = b if h == g else a
                assert all(ab[c] == src[c] for c in other), (r, g, h)
    assert realize(camp, 13) == realize(camp, 13)  # a run's inputs depend on its id alone


@pytest.mark.parametrize("extra, item", [
    ('\n[sweep]\n"integrator.rtol" = [1e-6, 1e-7]\n', "analysis.sobol"),
])
def test_bad_analysis_tables_are_refused(tmp_path: Path, extra: str, item: str) -> None:
    with pytest.raises(spec.CampaignError) as exc:
        _camp(tmp_path, extra=extra)
    assert exc.value.item == item
    p = tmp_path / "bad.toml"
    for text, bad in ((DESIGNED.format(n=6), "analysis.n"),
                      ("runs = 7\n" + DESIGNED.format(n=8), "runs"),
                      (DESIGNED.format(n=8).replace("sobol = true", "sobol = 1"),
                       "analysis.sobol")):
        p.write_text(text)
        with pytest.raises(spec.CampaignError) as exc:
            spec.load(str(p))
        assert exc.value.item == bad
    with pytest.raises(spec.CampaignError, match="exactly 40 runs"):
        _camp(tmp_path).with_runs(50)


def test_a_designed_campaign_reports_sobol_indices(tmp_path: Path) -> None:
    camp = _camp(tmp_path)
    rows = run_batch(camp, list(range(camp.runs)))
    with Store(tmp_path / "out", camp) as store:
        store.append(rows)
        df = store.compact()
    assert isinstance(df, pd.DataFrame) and len(df) == camp.runs
    md = write_report(camp, tmp_path / "out", df).read_text()
    assert "## Sobol indices" in md and "`limits.mu`" in md and "`agents.inertia`" in md
    assert (tmp_path / "out" / "sobol.png").is_file()
