"""The derivation.json contract and the Markdown report."""

from __future__ import annotations

import json

import sympy as sp
from conftest import CHECK_NAMES

from elsync.derive import report

KEYS = {"system", "q", "qd", "parameters", "lagrangian", "M", "C", "G", "regressors", "checks"}
CHECKS = set(CHECK_NAMES)


def test_json_contract_and_round_trip(derived) -> None:
    der = derived("pendulum")
    data = json.loads(report.json_text(der))
    assert KEYS <= set(data)
    assert CHECKS <= set(data["checks"])
    assert sp.sympify(data["M"]) == der.dynamics.M  # srepr round trip
    assert [sp.sympify(s) for s in data["q"]] == list(der.spec.q)
    assert sp.sympify(data["lagrangian"]) == der.spec.lagrangian
    for name, reg in data["regressors"].items():
        assert set(reg) >= {"exists", "theta", "phi", "mask"}
        if reg["exists"]:
            theta = [sp.sympify(t) for t in reg["theta"]]
            assert tuple(theta) == der.regressors[name].theta
    for c in data["checks"].values():
        assert c["holds"] in (True, False, None) and isinstance(c["residual"], str)
    assert data["checks"]["proposition_2_paper_D2"]["holds"] is False
    assert "sin" in data["checks"]["proposition_2_paper_D2"]["residual"]


def test_json_reports_every_structure(derived) -> None:
    der = derived("spacecraft")
    data = json.loads(report.json_text(der))
    meta = data["structures"]
    assert meta["default"] == "full" and meta["names"] == ["full", "masked"]
    assert meta["failed"] == {"full": [], "masked": []}
    for name in ("theorem_1", "theorem_1_with_injection", "theorem_2",
                 "theorem_2_with_sibling_injection"):
        entry = data["checks"][name]
        assert set(entry["structures"]) == {"full", "masked"}
        assert entry["structures"]["full"]["holds"] is entry["holds"]
        assert set(entry["structures"]["masked"]) >= {"holds", "residual", "why", "parts"}
    assert "structures" not in data["checks"]["regressor_M"]
    # masks: full is all ones, masked is the regressor's structural pattern
    full_C = meta["masks"]["full"]["leader"]["C"]
    assert full_C == [[1] * der.regressors["C"].m] * 3
    assert meta["masks"]["masked"]["leader"]["C"] == [
        [int(v) for v in row] for row in der.regressors["C"].mask.tolist()
    ]
    assert set(meta["masks"]["full"]["follower"]) == {"M", "C", "L", "MC", "G", "MG"}


def test_masked_failure_is_visible(derived) -> None:
    """A structure whose required proofs fail is listed with its failing checks (arm)."""
    data = json.loads(report.json_text(derived("planar_arm2")))
    assert "theorem_1" in data["structures"]["failed"]["masked"]
    t1 = data["checks"]["theorem_1"]["structures"]["masked"]
    assert t1["holds"] is False and t1["parts"]["adaptation"]["holds"] is False


def test_euler_poincare_has_null_lagrangian(derived) -> None:
    data = json.loads(report.json_text(derived("spacecraft")))
    assert data["lagrangian"] is None and data["reduced_lagrangian"]


def test_json_is_deterministic(derived) -> None:
    der = derived("spacecraft")
    assert report.json_text(der) == report.json_text(der)


def test_markdown_shows_everything(derived) -> None:
    der = derived("spacecraft")
    md = report.markdown(der, "<!-- banner -->")
    assert md.startswith("<!-- banner -->")
    assert "$$" in md and "\\omega_{x}" in md
    for name in CHECKS:
        assert f"`{name}`" in md
    assert "| `theorem_1_with_injection` | fails |" in md
    assert "## Estimate structures" in md
    assert "| `theorem_1` | holds | holds |" in md
    assert "| `theorem_1_with_injection` | fails (injection) | fails (injection) |" in md
