"""Campaign files: typed errors per bad key / distribution, seeds, dispersions, loader fuzz."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from elsync.runtime.campaign import dispersion, spec
from elsync.runtime.campaign.errors import (
    BaseScenarioError,
    CampaignError,
    CampaignNameError,
    CriteriaError,
    DispersionError,
    DistributionError,
    SweepError,
    UnknownCampaignError,
    UnknownKeyError,
)
from elsync.runtime.errors import RuntimeElsyncError

GOOD = {
    "base": "paper_mu1", "runs": 10, "seed": 7,
    "overrides": {"output": {"t_final": 1.0}},
    "sweep": {"integrator.rtol": [1e-6, 1e-7]},
    "dispersions": {
        "agents.inertia": {"dist": "uniform", "low": -0.2, "high": 0.2, "mode": "relative"},
        "agents.q0": {"dist": "normal", "std": 0.05, "mode": "offset", "agents": [1, 4]},
        "limits.mu": {"dist": "loguniform", "low": 0.5, "high": 200.0, "per": "run"},
        "integrator.method": {"dist": "choice", "values": ["dopri5", "rk4"], "per": "run"},
    },
    "criteria": {"tau_c_ratio": 2.0, "rms_sync_error": 1e-2, "window": 0.5,
                 "no_saturation_after": 0.5, "estimates_bounded": True},
}


def good() -> dict:
    return copy.deepcopy(GOOD)


def test_good_campaign_loads_and_shipped_campaigns_load() -> None:
    c = spec.from_dict(good(), "ok")
    assert c.name == "ok" and c.runs == 10 and c.n == 3 and len(c.dispersions) == 4
    assert c.criteria.names() == ["tau_c_ratio", "rms_sync_error", "no_saturation_after",
                                  "estimates_bounded"]
    for name in spec.known():
        camp = spec.load(name)
        assert camp.name == name and camp.runs >= 200
    assert {"paper_mu1_dispersions", "paper_mu100_dispersions"} <= set(spec.known())


def _set(d: dict, path: str, value) -> dict:
    keys = path.split("/")
    cur = d
    for k in keys[:-1]:
        cur = cur[k]
    if value is _DEL:
        del cur[keys[-1]]
    else:
        cur[keys[-1]] = value
    return d


_DEL = object()
BAD = [  # (path, value, error type, item named)
    ("bogus", 1, UnknownKeyError, "bogus"),
    ("name", "../x", CampaignNameError, "name"),
    ("name", "", CampaignNameError, "name"),
    ("runs", 0, CampaignError, "runs"),
    ("runs", 2.5, CampaignError, "runs"),
    ("runs", True, CampaignError, "runs"),
    ("seed", -1, CampaignError, "seed"),
    ("seed", "x", CampaignError, "seed"),
    ("base", "no_such_scenario", BaseScenarioError, "base"),
    ("base", _DEL, CampaignError, "base"),
    ("description", 3, CampaignError, "description"),
    ("overrides/gains", {"k_p": -1.0}, BaseScenarioError, "base"),
    ("overrides/nosuch", {}, UnknownKeyError, "overrides.nosuch"),
    ("dispersions/agents.inertia/dist", "cauchy", DistributionError,
     "dispersions.agents.inertia.dist"),
    ("dispersions/agents.inertia/high", -0.3, DistributionError,
     "dispersions.agents.inertia.high"),
    ("dispersions/agents.inertia/low", float("nan"), DistributionError,
     "dispersions.agents.inertia.low"),
    ("dispersions/agents.inertia/std", 1.0, DistributionError, "dispersions.agents.inertia.std"),
    ("dispersions/agents.inertia/mode", "times", DispersionError,
     "dispersions.agents.inertia.mode"),
    ("dispersions/agents.inertia/per", "axes", DispersionError,
     "dispersions.agents.inertia.per"),
    ("dispersions/agents.inertia/colour", 1, UnknownKeyError,
     "dispersions.agents.inertia.colour"),
    ("dispersions/agents.q0/std", 0.0, DistributionError, "dispersions.agents.q0.std"),
    ("dispersions/agents.q0/agents", [9], DispersionError, "dispersions.agents.q0.agents"),
    ("dispersions/agents.q0/agents", [1, 1], DispersionError, "dispersions.agents.q0.agents"),
    ("dispersions/limits.mu/low", 0.0, DistributionError, "dispersions.limits.mu.low"),
    ("dispersions/limits.mu/per", "axis", DispersionError, "dispersions.limits.mu"),
    ("dispersions/limits.mu/agents", [1], DispersionError, "dispersions.limits.mu.agents"),
    ("dispersions/integrator.method/values", [], DistributionError,
     "dispersions.integrator.method.values"),
    ("dispersions/integrator.method/values", ["dopri5", 1], DistributionError,
     "dispersions.integrator.method.values"),
    ("dispersions/integrator.method/values", ["dopri5", "euler"], DispersionError,
     "dispersions.integrator.method"),
    ("dispersions/integrator.method/weights", [1.0], DistributionError,
     "dispersions.integrator.method.weights"),
    ("dispersions/integrator.method/mode", "relative", DispersionError,
     "dispersions.integrator.method.mode"),
    ("dispersions/limits.nosuch", {"dist": "normal", "std": 1.0}, UnknownKeyError,
     "dispersions.limits.nosuch"),
    ("dispersions/agents.colour", {"dist": "normal", "std": 1.0}, UnknownKeyError,
     "dispersions.agents.colour"),
    ("dispersions/gains.k_p", {"dist": "normal", "std": 1.0, "rotation": 0.1},
     DispersionError, "dispersions.gains.k_p.rotation"),
    ("dispersions/reference.phase", {"dist": "uniform", "low": 0, "high": 1, "mode": "scale"},
     DispersionError, "dispersions.reference.phase"),
    ("dispersions/reference.r_mode", {"dist": "uniform", "low": 0, "high": 1, "mode": "offset"},
     DispersionError, "dispersions.reference.r_mode"),
    ("sweep/integrator.rtol", [], SweepError, "sweep.integrator.rtol"),
    ("sweep/integrator.rtol", [1e-6, 1e-6], SweepError, "sweep.integrator.rtol"),
    ("sweep/integrator.rtol", [1e-6, -1.0], SweepError, "sweep.integrator.rtol[1]"),
    ("sweep/integrator.nosuch", [1], UnknownKeyError, "sweep.integrator.nosuch"),
    ("sweep/limits.mu", "x", SweepError, "sweep.limits.mu"),
    ("criteria/tau_c", 1.0, UnknownKeyError, "criteria.tau_c"),
    ("criteria/tau_c_ratio", -1.0, CriteriaError, "criteria.tau_c_ratio"),
    ("criteria/window", 0.0, CriteriaError, "criteria.window"),
    ("criteria/estimates_bounded", "yes", CriteriaError, "criteria.estimates_bounded"),
]


@pytest.mark.parametrize(("path", "value", "err", "item"), BAD, ids=[
    b[0] + "=" + ("<deleted>" if b[1] is _DEL else repr(b[1])) for b in BAD])
def test_bad_campaign_gets_its_typed_error(path, value, err, item) -> None:
    raw = _set(good(), path, value)
    with pytest.raises(err) as ex:
        spec.from_dict(raw, "bad")
    assert ex.value.item == item, str(ex.value)


def test_swept_and_dispersed_conflict() -> None:
    raw = good()
    raw["sweep"]["limits.mu"] = [1.0, 100.0]
    with pytest.raises(SweepError, match="both swept and dispersed"):
        spec.from_dict(raw, "bad")


def test_files_unknown_name_bad_toml_and_bytes(tmp_path: Path) -> None:
    with pytest.raises(UnknownCampaignError) as ex:
        spec.load("nope")
    assert "paper_mu1_dispersions" in str(ex.value)
    with pytest.raises(UnknownCampaignError):
        spec.load("../campaigns/paper_mu1_dispersions")
    bad = tmp_path / "bad.toml"
    bad.write_text("runs = [")
    with pytest.raises(CampaignError, match="not valid"):
        spec.load(str(bad))
    bad.write_bytes(b"runs = 3\n\xff\xfe")
    with pytest.raises(CampaignError, match="not valid"):
        spec.load(str(bad))
    with pytest.raises(CampaignError) as ex:
        spec.load("paper_mu1_dispersions", runs=0)
    assert ex.value.item == "runs"


def test_seeds_do_not_depend_on_the_run_count() -> None:
    ss = np.random.SeedSequence(123).spawn(50)
    for i in (0, 7, 49):
        assert dispersion.run_seed(123, i) == int(ss[i].generate_state(1, np.uint64)[0] >> 1)
    c10 = spec.from_dict(good(), "s")
    c100 = c10.with_runs(100)
    assert c10.digest() == c100.digest()
    for i in range(10):
        assert dispersion.realize(c10, i) == dispersion.realize(c100, i)
    seeds = {dispersion.run_seed(123, i) for i in range(1000)}
    assert len(seeds) == 1000
    other = good()
    other["seed"] = 8
    assert dispersion.realize(spec.from_dict(other, "s"), 0)[2] != dispersion.realize(c10, 0)[2]


def test_relative_offset_and_per_semantics() -> None:
    c = spec.from_dict(good(), "s")
    base = {a["id"]: a for a in c.base_raw["agents"]}
    mus, methods = [], set()
    for i in range(200):
        raw, inputs, _ = dispersion.realize(c, i)
        for a in raw["agents"]:
            J, J0 = np.array(a["inertia"]), np.array(base[a["id"]]["inertia"])
            assert np.all(np.abs(J / J0 - 1) <= 0.2) and J.shape == (3,)
            q0 = np.array(a["q0"])
            if a["id"] in (1, 4):   # normal offsets on every axis, independently
                assert q0.shape == (3,) and len(set(q0.tolist())) == 3
            else:
                assert a["q0"] == base[a["id"]]["q0"]
        assert 0.5 <= raw["limits"]["mu"] <= 200.0 and inputs["in.limits.mu"] == raw[
            "limits"]["mu"]
        assert raw["integrator"]["rtol"] == (1e-6, 1e-7)[i % 2]
        mus.append(raw["limits"]["mu"])
        methods.add(raw["integrator"]["method"])
    # log-uniform: about half the draws below the geometric mean sqrt(0.5 * 200) = 10
    assert 70 < sum(m < 10.0 for m in mus) < 130
    assert methods == {"dopri5", "rk4"}


def test_full_inertia_stays_symmetric_positive_definite() -> None:
    d = spec.Dispersion("agents.inertia", "agents", "inertia",
                        spec.Distribution("uniform", (("low", -0.2), ("high", 0.2))),
                        "relative", "axis", None, 0.1)
    J0 = np.array([[2.0, 0.3, 0.1], [0.3, 1.0, -0.2], [0.1, -0.2, 0.5]])
    lam0 = np.linalg.eigvalsh(J0)
    for s in range(100):
        raw = {"agents": [{"id": 1, "inertia": J0.tolist()}]}
        inputs: dict = {}
        dispersion.apply_one(d, raw, np.random.default_rng(s), 3, inputs)
        J = np.array(raw["agents"][0]["inertia"])
        assert np.array_equal(J, J.T)
        lam = np.linalg.eigvalsh(J)
        assert lam.min() > 0
        mom = sorted(inputs[f"in.agents.1.inertia.moment[{i}]"] for i in range(3))
        assert np.allclose(lam, mom, rtol=1e-12)
        assert np.all(np.abs(np.array(mom) / lam0 - 1) <= 0.2 + 1e-12)
        assert any(abs(inputs[f"in.agents.1.inertia.rotation[{i}]"]) > 0 for i in range(3))


# --- bounded fuzz: every input loads or raises the project's typed error -----------------
KEYS = sorted(spec.TOP | {"x"})
LEAF = st.one_of(st.none(), st.booleans(), st.integers(-3, 10 ** 6),
                 st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=False),
                 st.text(max_size=8),
                 st.sampled_from(["paper_mu1", "uniform", "normal", "choice", "loguniform",
                                  "relative", "axis", "run", "agents.q0", "limits.mu"]))
VALUE = st.recursive(LEAF, lambda ch: st.one_of(st.lists(ch, max_size=4),
                                                st.dictionaries(st.sampled_from(
                                                    sorted(spec.DISP_KEYS | spec.CRITERIA | {
                                                        "agents.q0", "limits.mu", "output",
                                                        "integrator.rtol"})), ch, max_size=4)),
                     max_leaves=12)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(st.sampled_from(KEYS), VALUE, max_size=6))
def test_fuzz_random_tables(raw: dict) -> None:
    try:
        c = spec.from_dict(raw, "fuzz")
    except RuntimeElsyncError:
        return
    assert isinstance(c, spec.Campaign)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_fuzz_mutations_of_a_good_campaign(data) -> None:
    raw = good()
    for _ in range(data.draw(st.integers(1, 3))):
        sec = data.draw(st.sampled_from(["dispersions", "sweep", "criteria", "top"]))
        tab = raw if sec == "top" or not isinstance(raw.get(sec), dict) else raw[sec]
        key = data.draw(st.sampled_from(sorted(tab) + ["new"]))
        if sec == "dispersions" and isinstance(tab.get(key), dict) and data.draw(st.booleans()):
            tab = tab[key]
            key = data.draw(st.sampled_from(sorted(spec.DISP_KEYS)))
        tab[key] = data.draw(VALUE)
    try:
        c = spec.from_dict(raw, "fuzz")
    except RuntimeElsyncError:
        return
    for i in range(3):  # a loaded campaign realizes its runs (their validity is a run status)
        dispersion.realize(c, i)


@settings(max_examples=60, deadline=None)
@given(st.binary(max_size=200))
def test_fuzz_bytes(tmp_path_factory, blob: bytes) -> None:
    p = tmp_path_factory.mktemp("fz") / "c.toml"
    p.write_bytes(b'base = "paper_mu1"\nruns = 2\nseed = 1\n' + blob)
    try:
        spec.load(str(p))
    except RuntimeElsyncError:
        pass


def test_shipped_file_is_what_docs_describe() -> None:
    raw = tomllib.loads((spec.CAMPAIGNS / "paper_mu100_dispersions.toml").read_text())
    c = spec.load("paper_mu100_dispersions")
    assert c.criteria.tau_c_ratio == raw["criteria"]["tau_c_ratio"]
    assert dict(c.sweep)["integrator.rtol"] == tuple(raw["sweep"]["integrator.rtol"])


def test_report_when_every_run_passes(tmp_path: Path) -> None:
    """Regression: Wilson intervals at rate 1 (hi rounds below the rate) must plot."""
    import pandas as pd

    from elsync.runtime.campaign.report import wilson, write_report

    c = spec.from_dict(good(), "rep")
    n = 8
    df = pd.DataFrame({"run_id": range(n), "status": ["ok"] * n, "error": [""] * n,
                       "sweep.integrator.rtol": [1e-6, 1e-7] * (n // 2),
                       "in.limits.mu": np.linspace(1, 2, n),
                       "m.peak_tau_c_ratio": np.linspace(1.1, 1.9, n),
                       "m.max_saturated_fraction": np.linspace(0, 0.1, n),
                       "m.max_final_error": np.linspace(1e-3, 2e-3, n),
                       "m.max_rms_error": np.linspace(1e-3, 3e-3, n), "pass": [True] * n})
    for name in c.criteria.names():
        df[f"pass.{name}"] = True
    md = write_report(c, tmp_path, df).read_text()
    assert "| all runs | all criteria | 8/8 | 1.000 |" in md
    assert (tmp_path / "pass_rates.png").stat().st_size > 1000
    assert wilson(8, 8)[1] == pytest.approx(1.0) and wilson(0, 8)[0] == pytest.approx(0.0)


def test_auto_batch_is_one_run_per_task_for_small_campaigns_and_bounded_for_large_ones() -> None:
    from elsync.runtime.campaign.execute import MAX_BATCH, auto_batch

    assert auto_batch(12, 2) == 1 and auto_batch(63, 2) == 1 and auto_batch(0, 0) == 1
    assert auto_batch(64, 2) == 2 and auto_batch(1000, 2) == MAX_BATCH == 16
    assert auto_batch(1000, 64) == 1                 # many workers: spread, not batch


def test_bounds_that_match_the_run_and_physics() -> None:
    """A name over 128 characters, a criteria window longer than the run, and a dispersion whose
    support reaches a non-positive inertia are refused at load, naming the key."""
    raw = good()
    raw["name"] = "n" * 300
    with pytest.raises(CampaignNameError):
        spec.from_dict(raw, "long")
    raw = good()
    raw.setdefault("overrides", {}).setdefault("output", {})["t_final"] = 2.0
    raw.setdefault("criteria", {}).update({"rms_sync_error": 1.0, "window": 5.0})
    with pytest.raises(CriteriaError, match="longer than the run"):
        spec.from_dict(raw, "window")
    raw = good()
    raw["dispersions"] = {"agents.inertia": {"dist": "normal", "mean": 0.0, "std": 0.3,
                                             "mode": "relative"}}
    with pytest.raises(DispersionError, match="dispersions.agents.inertia"):
        spec.from_dict(raw, "support")  # 1 - 6 x 0.3 < 0: an inertia the draws can reach
    raw["dispersions"]["agents.inertia"]["std"] = 0.05  # 1 +- 0.3: positive over the support
    spec.from_dict(raw, "support")
