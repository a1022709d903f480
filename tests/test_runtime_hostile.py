"""Data never executes (issue 9): a scenario's ``system`` naming a folder with a crafted
derivation.json / layout.json is refused with a typed error, and nothing in it runs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from test_runtime_output import short_raw, write_toml

from elsync.runtime.cli import main
from elsync.runtime.errors import RuntimeElsyncError, SystemNotFoundError
from elsync.runtime.system import load_system, resolve


def hostile_folder(root: Path, mark: Path, layout: object | None = None) -> Path:
    """A folder that looks like a generated system whose files would run os.system if any
    tool sympify'd or eval'd them."""
    d = root / "evil"
    d.mkdir()
    payload = f"__import__('os').system('touch {mark}')"
    der = {"parameters": [payload], "q": [payload], "qd": [payload], "M": payload,
           "regressors": {"M": {"exists": True, "Theta": payload}}}
    (d / "derivation.json").write_text(json.dumps(der))
    (d / "manifest.json").write_text(json.dumps({"elsync": "0.1.0", "system": "spacecraft"}))
    (d / "spacecraft.h").write_text(f"/* {payload} */\n")
    if layout is not None:
        (d / "layout.json").write_text(json.dumps(layout))
    return d


@pytest.mark.parametrize("layout", [
    None,
    {"schema": "elsync.layout/1", "system": "x; rm -rf /", "n": 3},
    {"schema": "elsync.layout/1", "system": "spacecraft", "n": "__import__('os')"},
    {"schema": "elsync.layout/1", "system": "spacecraft", "n": 3, "parameters": ["a"],
     "q": ["a", "b", "c"], "qd": ["a", "b", "c"], "structures": ["full"],
     "default_structure": "full",
     "leader": {"members": [{"name": "K_tau", "offset": 0, "size": "9*9"}], "size": 9}},
    [1, 2, 3],
])
def test_hostile_system_folder_refused_nothing_executed(tmp_path: Path, monkeypatch,
                                                        layout) -> None:
    mark = tmp_path / "EXECUTED"
    evil = hostile_folder(tmp_path, mark, layout)
    raw = short_raw(system=str(evil), name="hostile")
    scen = write_toml(tmp_path / "hostile.toml", raw)
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", str(scen), "--quiet", "--no-figures"]) == 2
    assert main(["simulate", "paper_mu1", "--quiet", "--no-figures", "--generated",
                 str(evil)]) == 2
    with pytest.raises(RuntimeElsyncError):
        load_system(resolve(str(evil)))
    assert not mark.exists()
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


@pytest.mark.parametrize("system", ["no_such_system", "", 42, None, "../../etc", "/"])
def test_unknown_system_is_typed(system) -> None:
    with pytest.raises(SystemNotFoundError):
        resolve(system)
