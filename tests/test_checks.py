"""The check registry (derive/checks.py): the one home of the check names, what is required,
what runs per structure, notes and known fixes; the derivation, the report, the pipeline and
the command line read it."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

from conftest import CHECK_NAMES

from elsync.derive import checks, derivation, report
from elsync.derive.derivation import derive

ROOT = Path(__file__).resolve().parents[1]


def test_registry_covers_the_contract_and_every_derivation_check(derived) -> None:
    # CHECK_NAMES: the contract of derivation.json written independently of derive/
    assert set(CHECK_NAMES) <= set(checks.NAMES)
    der = derived("spacecraft")
    assert list(der.checks) == list(checks.NAMES)  # run and reported in registry order
    assert derivation.REQUIRED == checks.REQUIRED
    assert set(der.structures["full"]) == set(checks.STRUCTURE_CHECKS)
    for c in checks.REGISTRY:
        assert (c.compute is None) == (c.group is not None), c.name
        assert c.doc, c.name
        assert der.checks[c.name].note == c.note, c.name


def test_json_and_markdown_carry_required_and_fixes(derived) -> None:
    der = derived("planar_arm2")
    data = json.loads(report.json_text(der))
    for name in checks.NAMES:
        assert data["checks"][name]["required"] == checks.spec(name).required
    assert "leaders-only" in data["checks"]["regressor_M2M1"]["fix"]
    assert "fix" not in data["checks"]["M_symmetric"]
    assert "Known fixes of the failed required checks" in report.markdown(der, "<!-- b -->")


def test_the_scalar_lambda_fix_is_offered_exactly_when_it_applies(derived) -> None:
    full = derived("spacecraft_full")  # LAMBDA_FORM = "scalar": every required check holds
    assert full.failed() == [] and checks.fixes(full) == {}
    diagonal = derive(replace(full.spec, lambda_form="diagonal"))
    assert diagonal.failed() == ["theorem_2"]
    assert 'LAMBDA_FORM = "scalar"' in checks.fixes(diagonal)["theorem_2"]
    # a diagonal inertia with a diagonal Lambda proves Theorem 2: no fix to offer
    assert checks.fixes(derived("spacecraft")) == {}


def test_the_command_line_prints_the_fix(tmp_path: Path, capsys, derived) -> None:
    from elsync.derive import cli

    code = cli.main(["derive", "planar_arm2", "--out", str(tmp_path), "-q"])
    out = capsys.readouterr()
    assert code == 1
    assert "fix: no follower law exists" in out.out
