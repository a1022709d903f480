"""Every graph and parameter rejection raises its typed error, naming the item, writing nothing."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path

import pytest

from derive.errors import ElsyncError
from runtime import errors as E
from runtime.scenario import SCENARIOS, from_dict, load

BASE = tomllib.loads((SCENARIOS / "paper_mu1.toml").read_text())


def scen(**changes) -> dict:
    raw = copy.deepcopy(BASE)
    for key, value in changes.items():
        if "." in key:
            sec, k = key.split(".")
            raw[sec][k] = value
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
    from runtime.cli import main

    raw = (SCENARIOS / "paper_mu1.toml").read_text().replace("[3, 6]]", "[3, 6], [4, 4]]")
    bad = tmp_path / "bad.toml"
    bad.write_text(raw)
    out = tmp_path / "out"
    assert main(["simulate", str(bad), "--quiet", "--out", str(out)]) == 2
    assert not out.exists() and list(tmp_path.iterdir()) == [bad]
