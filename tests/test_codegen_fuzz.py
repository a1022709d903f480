"""Bounded C fuzz under ASan/UBSan (issue 9): extreme-but-finite and special inputs into every
entry point; OK only with finite outputs, else the safe outputs and nothing committed.
Longer runs: ``make fuzz-c``."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from elsync.derive import systems
from elsync.derive.codegen import generate
from elsync.derive.derivation import derive

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "embedded" / "tools"))
import fuzz_c  # noqa: E402

CALLS = 3000  # per entry point and build (13 entry points): bounded for make test


@pytest.fixture(scope="module", params=("spacecraft", "pendulum"))
def folder(request, tmp_path_factory):
    name = request.param
    out = tmp_path_factory.mktemp(f"fz_{name}") / name
    generate(derive(systems.load(name)), out, [])
    return out


@pytest.mark.parametrize("single", [False, True])
def test_fuzz_every_entry_point(folder, single):
    res = fuzz_c.run(folder, folder.name, single, CALLS, seed=7)
    assert res["failures"] == 0, res["log"]
    assert len(res["entries"]) == 13
    for name, (n, ok, refused) in res["entries"].items():
        assert n == CALLS and ok + refused == n, name
        assert ok > 0 and refused > 0, (name, ok, refused)  # both sides exercised
