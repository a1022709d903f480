"""Every graph and parameter rejection raises its typed error, naming the item, writing nothing."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path

import pytest

from elsync.derive.errors import ElsyncError
from elsync.runtime import errors as E
from elsync.runtime.scenario import SCENARIOS, from_dict, load

BASE = tomllib.loads((SCENARIOS / "paper_mu1.toml").read_text())


def scen(**changes) -> dict:
    raw = copy.deepcopy(BASE)
    for key, value in changes.items():
        if "." in key:
            sec, k = key.split(".")
            raw.setdefault(sec, {})[k] = value
        else:
            raw[key] = value
    return raw


def agent(raw: dict, aid: int) -> dict:
    return next(a for a in raw["agents"] if a["id"] == aid)


def test_paper_scenario_is_valid() -> None:
    sc = from_dict(scen(), "ok")
    assert [a.id for a in sc.agents] == [1, 2, 3, 4, 5, 6]
    assert {a.id: a.pred for a in sc.agents} == {1: 0, 2: 0, 3: 0, 4: 1, 5: 2, 6: 3}


@pytest.mark.parametrize("edges, err, item", [
    ([[0, 1], [0, 2], [0, 3], [1, 4], [2, 5], [3, 6], [4, 4]], E.SelfLoopError, "[4, 4]"),
    ([[0, 1], [0, 2], [0, 3], [1, 4], [2, 5], [3, 6], [1, 4]], E.DuplicateEdgeError, "[1, 4]"),
    ([[0, 1], [0, 2], [0, 3], [1, 4], [2, 5], [3, 6], [2, 4]], E.MultiplePredecessorsError,
     "node 4"),
    ([[0, 1], [0, 2], [0, 3], [1, 4], [2, 5]], E.OrphanError, "node 6"),
    ([[0, 1], [0, 2], [0, 3], [1, 4], [2, 5], [3, 9]], E.UnknownNodeError, "[3, 9]"),
    ([[0, 1], [0, 2], [5, 3], [1, 4], [3, 5], [3, 6]], E.CycleError, "node 3"),
    ([[0, 1], [0, 2], [0, 3], [1, 4], [2, 5], [3, 6], [6, 0]], E.CycleError, "[6, 0]"),
])
def test_graph_rejections(edges, err, item) -> None:
    with pytest.raises(err) as exc:
        from_dict(scen(edges=edges), "bad")
    assert isinstance(exc.value, E.GraphError) and isinstance(exc.value, ElsyncError)
    assert item in exc.value.item and item in str(exc.value)


def _with_agent(key: str, value) -> dict:
    raw = scen()
    agent(raw, 5)[key] = value
    return raw


@pytest.mark.parametrize("raw, err, item", [
    (_with_agent("q0", [0.1, 0.2]), E.VectorLengthError, "agent 5.q0"),
    (_with_agent("qd0", [0.1, 0.2, 0.3, 0.4]), E.VectorLengthError, "agent 5.qd0"),
    (_with_agent("inertia", [0.1, 0.2]), E.VectorLengthError, "agent 5.inertia"),
    (scen(**{"limits.tau_max": [1.0, 1.0]}), E.VectorLengthError, "limits.tau_max"),
    (_with_agent("inertia", [[0.1, 0.01, 0], [0, 0.1, 0], [0, 0, 0.1]]), E.InertiaError,
     "agent 5.inertia"),
    (_with_agent("inertia", [[0.1, 0.2, 0], [0.2, 0.1, 0], [0, 0, 0.1]]), E.InertiaError,
     "agent 5.inertia"),
    (_with_agent("inertia", [0.1, -0.2, 0.1]), E.InertiaError, "agent 5.inertia"),
    (_with_agent("inertia", [0.1, 0.0, 0.1]), E.InertiaError, "agent 5.inertia"),
    (scen(**{"limits.mu": -1.0}), E.LimitError, "limits.mu"),
    (scen(**{"limits.mu": float("nan")}), E.LimitError, "limits.mu"),
    (scen(**{"limits.delta": 0.0}), E.LimitError, "limits.delta"),
    (scen(**{"limits.delta": -0.1}), E.LimitError, "limits.delta"),
    (scen(**{"limits.delta": 1.0}), E.LimitError, "limits.delta"),
    (scen(**{"limits.delta": 1.5}), E.LimitError, "limits.delta"),
    (scen(**{"limits.tau_max": 0.0}), E.LimitError, "limits.tau_max"),
    (scen(**{"limits.tau_max": -1.0}), E.LimitError, "limits.tau_max"),
    (scen(**{"gains.k_p": 0.0}), E.ParameterError, "gains.k_p"),
])
def test_parameter_rejections(raw, err, item) -> None:
    with pytest.raises(err) as exc:
        from_dict(raw, "bad")
    assert isinstance(exc.value, E.ParameterError)
    assert exc.value.item == item and item in str(exc.value)


def test_unknown_key_and_scenario(tmp_path: Path) -> None:
    with pytest.raises(E.ScenarioError, match="gains.kp"):
        from_dict(scen(**{"gains.kp": 3.0}), "bad")
    with pytest.raises(E.UnknownScenarioError) as exc:
        load("no_such_scenario")
    assert "paper_mu1" in exc.value.known


def test_cli_rejection_writes_nothing(tmp_path: Path) -> None:
    from elsync.runtime.cli import main

    raw = (SCENARIOS / "paper_mu1.toml").read_text().replace("[3, 6]]", "[3, 6], [4, 4]]")
    bad = tmp_path / "bad.toml"
    bad.write_text(raw)
    out = tmp_path / "out"
    assert main(["simulate", str(bad), "--quiet", "--out", str(out)]) == 2
    assert not out.exists() and list(tmp_path.iterdir()) == [bad]


@pytest.mark.parametrize("raw, err, item", [
    (scen(inject="false"), E.ScenarioError, "inject"),
    (scen(inject=1), E.ScenarioError, "inject"),
    (scen(description=42), E.ScenarioError, "description"),
    (scen(**{"output.dt": 100.0}), E.ParameterError, "output.dt"),
    (scen(**{"output.t_final": float("inf")}), E.ParameterError, "output.t_final"),
    (scen(**{"output.t_final": 1e300}), E.SizeLimitError, "output.dt"),
    (scen(**{"output.dt": 1e-9}), E.SizeLimitError, "output.dt"),
    (scen(**{"integrator.hmin": -1.0}), E.ParameterError, "integrator.hmin"),
    (scen(**{"integrator.hmin": 0.0}), E.ParameterError, "integrator.hmin"),
    (scen(**{"integrator.hmax": 0.0}), E.ParameterError, "integrator.hmax"),
    (scen(**{"integrator.hmax": -1.0}), E.ParameterError, "integrator.hmax"),
    (scen(**{"integrator.hmin": 1e-3, "integrator.hmax": 1e-4}), E.ParameterError,
     "integrator.hmin"),
    (scen(**{"integrator.max_steps": float("inf")}), E.ParameterError, "integrator.max_steps"),
    (scen(**{"integrator.max_steps": float("nan")}), E.ParameterError, "integrator.max_steps"),
    (scen(**{"integrator.max_steps": 10.5}), E.ParameterError, "integrator.max_steps"),
    (scen(**{"integrator.max_steps": 0}), E.ParameterError, "integrator.max_steps"),
    (scen(**{"integrator.max_steps": True}), E.ParameterError, "integrator.max_steps"),
    (scen(**{"integrator.rtol": float("nan")}), E.ParameterError, "integrator.rtol"),
    (scen(**{"reference.amplitude": float("inf")}), E.ParameterError, "reference.amplitude"),
    (scen(**{"estimates.structure": "diagonal"}), E.StructureError, "estimates.structure"),
    (scen(**{"estimates.structure": 3}), E.StructureError, "estimates.structure"),
    (scen(**{"metrics.window": 1e9}), E.ParameterError, "metrics.window"),
    (scen(gains=[1, 2]), E.ScenarioError, "gains"),
    (scen(agents=[{"id": 1}] * 1_000_001), E.SizeLimitError, "agents"),
])
def test_nonsense_refused(raw, err, item) -> None:
    with pytest.raises(err) as exc:
        from_dict(raw, "bad")
    assert exc.value.item == item, str(exc.value)


def test_structure_error_lists_known() -> None:
    with pytest.raises(E.StructureError) as exc:
        from_dict(scen(**{"estimates.structure": "diagonal"}), "bad")
    assert exc.value.known and all(k in str(exc.value) for k in exc.value.known)


def test_max_steps_integral_float_accepted() -> None:
    assert from_dict(scen(**{"integrator.max_steps": 1e6}), "ok").max_steps == 1_000_000


@pytest.mark.parametrize("content, what", [
    (b"name = \"x\"\n\xff\xfe = 1\n", "not UTF-8"),
    (b"a = " + b"[" * 5000 + b"]" * 5000 + b"\n", "nested too deeply"),
    (b"x = " + b"{ y = " * 3000 + b"1" + b" }" * 3000, "nested too deeply"),
    (b"[[agents]]\nid = 1\n" * 300_000, "larger than"),
    (b"system = \n", "not valid TOML"),
])
def test_bad_files_typed(tmp_path: Path, content: bytes, what: str) -> None:
    from elsync.runtime.cli import main

    f = tmp_path / "bad.toml"
    f.write_bytes(content)
    with pytest.raises(E.ScenarioError, match=what):
        load(str(f))
    assert main(["simulate", str(f), "--quiet", "--out", str(tmp_path / "o")]) == 2
    assert not (tmp_path / "o").exists()


def test_long_chain_and_wide_star_trees() -> None:
    """O(N) tree validation: a 16 000-agent chain (and a deep cycle is still named)."""
    from elsync.runtime.graph import tree

    n = 16_000
    edges = [[0, 1]] + [[k, k + 1] for k in range(1, n)]
    pred, order = tree("chain", edges, list(range(1, n + 1)))
    assert order == list(range(1, n + 1)) and pred[n] == n - 1
    cyc = [[0, 1]] + [[k, k + 1] for k in range(2, n)] + [[n, 2]]
    with pytest.raises(E.CycleError, match="node 2"):
        tree("cycle", cyc, list(range(1, n + 1)))
    star = [[0, k] for k in range(1, n + 1)]
    assert len(tree("star", star, list(range(1, n + 1)))[1]) == n


def test_network_del_quiet_after_failed_create(monkeypatch) -> None:
    import gc

    import numpy as np

    from elsync.runtime import native

    seen = []
    monkeypatch.setattr("sys.unraisablehook", lambda u: seen.append(u))
    lib = native.load("spacecraft", SCENARIOS.parent / "generated" / "spacecraft")
    with pytest.raises(E.SimulationError):
        native.Network(lib, dict(n_agents=0, pred=np.zeros(1, np.int32),
                                 order=np.zeros(0, np.int32), n_params=3, params=np.zeros((1, 3)),
                                 n_gains=15, gains=np.zeros((1, 15)), ref=np.zeros(13), inject=1,
                                 integrator=0, rtol=1e-6, atol=1e-9, h0=1e-5, hmin=1e-12,
                                 hmax=0.0, max_steps=100, structure=0))
    gc.collect()
    assert seen == []


@pytest.mark.parametrize(("section", "values", "item"), [
    ("integrator", {"method": "rk4", "dt": 1e-12}, "integrator.dt"),
    ("integrator", {"hmin": 5e-324}, "integrator.hmin"),
    ("integrator", {"max_steps": 10 ** 12}, "integrator.max_steps"),
])
def test_runs_that_never_end_are_refused_before_they_start(section, values, item) -> None:
    raw = scen()
    raw[section] = {**raw.get(section, {}), **values}
    with pytest.raises(ElsyncError) as ex:
        from_dict(raw, "endless")
    assert item in str(ex.value)


def test_the_triangle_inequality_of_principal_moments() -> None:
    """The paper's follower 5, [0.4, 0.08, 0.04] as printed, has no rigid body: refused unless
    the scenario says allow_unphysical (the shipped paper scenarios do), then recorded."""
    raw = scen()
    raw.pop("allow_unphysical", None)
    with pytest.raises(E.InertiaError, match=r"agent 5: principal moments \[0.4, 0.08, 0.04\]"):
        from_dict(raw, "unphysical")
    sc = from_dict({**raw, "allow_unphysical": True}, "unphysical")
    assert sc.unphysical == (5,)
    assert load("paper_mu1").unphysical == (5,)
    ok = copy.deepcopy(raw)
    agent(ok, 5)["inertia"] = [0.1, 0.08, 0.04]
    assert from_dict(ok, "physical").unphysical == ()


def test_a_scenarios_required_keys_are_reported_at_once() -> None:
    """REQUIRED is exact: a scenario holding only those keys loads, and without any subset of
    them the one error names every absent key."""
    from elsync.runtime.errors import ScenarioError as _ScenarioError
    from elsync.runtime.scenario import REQUIRED, from_dict

    def minimal() -> dict:
        return {"system": "spacecraft", "edges": [[0, 1]],
                "agents": [{"id": 1, "params": [1.0, 1.0, 1.0]}],
                "gains": {"k_p": 50.0, "k_v": 10.0, "Q": 10.0, "S": 10.0},
                "limits": {"tau_max": 1.0, "delta": 0.1, "mu": 1.0}, "output": {"t_final": 1.0}}

    assert from_dict(minimal(), "minimal").t_final == 1.0
    for drop in ([k] for k in REQUIRED):
        raw = minimal()
        for key in drop:
            sec, _, sub = key.partition(".")
            del (raw[sec] if sub else raw)[sub or sec]
        with pytest.raises(_ScenarioError, match="required and missing") as err:
            from_dict(raw, "minimal")
        assert err.value.item == ", ".join(drop)
    with pytest.raises(_ScenarioError) as err:
        from_dict({"system": "spacecraft"}, "bare")
    assert err.value.item == ", ".join(k for k in REQUIRED if k != "system")

