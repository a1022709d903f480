"""The 2-link arm network cannot be built (issue 10 item 4): planar_arm2's cross-agent regressor
M2M1 provably has no finite linear-in-parameters form, so no C library exists for it, not even
with the override. Derived (report only, about 8 s of CPU) into a temp folder: ``elsync derive``
says so (exit 1), and simulating ``arm2_network`` on that folder is a typed error naming M2M1,
through the Python API and the command line (exit 2, no traceback)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from runtime import errors as E
from runtime import simulate
from runtime.cli import main

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def arm2(tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    out = tmp_path_factory.mktemp("gen")
    res = subprocess.run([sys.executable, "-m", "derive", "derive", "planar_arm2", "--out",
                          str(out), "-q"], cwd=ROOT, capture_output=True, text=True, timeout=900)
    return out / "planar_arm2", res


def test_derive_says_no_library_can_exist(arm2) -> None:
    folder, res = arm2
    assert res.returncode == 1, res.stderr
    assert "not even with --allow-failed-checks" in res.stderr
    assert "M2M1 (no finite form)" in res.stderr
    assert (folder / "derivation.md").is_file() and not (folder / "layout.json").exists()


def test_simulating_the_arm_network_names_the_missing_regressor(arm2, tmp_path: Path,
                                                                 capsys) -> None:
    folder, _ = arm2
    with pytest.raises(E.SystemNotFoundError, match=r"M2M1.*no finite linear-in-parameters"):
        simulate("arm2_network", generated=folder)
    assert main(["simulate", "arm2_network", "--quiet", "--generated", str(folder), "--out",
                 str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "follower law (35)" in err and "cannot be built" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_undecided_regressor_is_named_as_such(arm2, tmp_path: Path) -> None:
    """A regressor not formed within the budget (``decided: false``; derived for real under a
    tiny work budget in tests/test_cross_form.py) is not called non-existent."""
    import json
    import shutil

    folder, _ = arm2
    copy = tmp_path / "planar_arm2"
    shutil.copytree(folder, copy)
    der = json.loads((copy / "derivation.json").read_text())
    assert der["regressors"]["M2M1"]["decided"] is True
    der["regressors"]["M2M1"]["decided"] = False
    (copy / "derivation.json").write_text(json.dumps(der))
    with pytest.raises(E.SystemNotFoundError, match="not formed within the derivation's "
                       "expansion budget"):
        simulate("arm2_network", generated=copy)
