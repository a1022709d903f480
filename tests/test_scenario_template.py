"""``elsync scenario new SYSTEM`` (issue 23): a scenario to start from, for every committed
library, that loads and lists every key its sections accept; never over a user's file."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from elsync.runtime import template
from elsync.runtime.scenario import SECTIONS, from_dict
from elsync.runtime.system import load_system

ROOT = Path(__file__).resolve().parents[1]
SYSTEMS = sorted(p.parent.name for p in (ROOT / "generated").glob("*/layout.json"))


@pytest.mark.parametrize("system", SYSTEMS)
def test_the_template_of_every_library_loads(system: str) -> None:
    sysi = load_system(ROOT / "generated" / system)
    body = template.text(sysi, 3, 2)
    raw = tomllib.loads(body)
    sc = from_dict(raw, "t", sysi.folder)
    assert len(sc.agents) == (3 if sysi.leaders_only else 5)
    for sec, keys in SECTIONS.items():
        for key in keys:
            assert f"\n{key} = " in body or f"# {key} = " in body or \
                f"\n{key} = " in body.replace("# ", ""), (sec, key)


def test_cli_writes_once_and_the_run_simulates(tmp_path: Path) -> None:
    out = tmp_path / "mine.toml"
    run = [sys.executable, "-m", "elsync", "scenario", "new", "spacecraft", "--out", str(out)]
    assert subprocess.run(run, capture_output=True, text=True).returncode == 0
    before = out.read_text()
    proc = subprocess.run(run, capture_output=True, text=True)
    assert proc.returncode == 2 and "exists" in proc.stderr and "Traceback" not in proc.stderr
    assert out.read_text() == before
    for bad in (["nosuch"], ["spacecraft", "--leaders", "0"]):
        proc = subprocess.run([sys.executable, "-m", "elsync", "scenario", "new", *bad, "--out",
                               str(tmp_path / "x.toml")], capture_output=True, text=True)
        assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    over = {"output": {"t_final": 0.5}, "metrics": {"window": 0.5}}
    from elsync.runtime.scenario import load
    from elsync.runtime.simulate import simulate

    res = simulate(load(str(out), over))
    assert res.y.shape[0] == 51
