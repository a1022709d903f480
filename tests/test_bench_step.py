"""benchmarks/bench_step.py builds and runs both libraries; their step bounds agree."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
import bench_step  # noqa: E402


def _have_baseline() -> bool:
    return subprocess.run(["git", "-C", str(ROOT), "cat-file", "-e",
                           f"{bench_step.BASELINE}:generated/spacecraft/spacecraft.c"],
                          capture_output=True).returncode == 0


@pytest.mark.skipif(shutil.which("gcc") is None or not _have_baseline(),
                    reason="needs gcc and the git history of the baseline commit")
def test_both_programs_run_and_their_step_bounds_agree(tmp_path):
    """The baseline's trigonometric Cardano bound and this tree's libm-free Newton bound give the
    same dt_max after the same steps (1e-8 relative: the accuracy both state)."""
    dt = {}
    for name, rev, masked in (("base", bench_step.BASELINE, False), ("now", None, True)):
        bench_step._sources(rev, tmp_path / name)
        exe = bench_step._build(tmp_path / name, masked, 100, 2, False)
        ns, dt[name] = (float(x) for x in subprocess.run(
            [str(exe)], check=True, capture_output=True, text=True).stdout.split())
        assert ns > 0
    assert dt["now"] > 0 and abs(dt["now"] - dt["base"]) <= 1e-8 * dt["base"], dt
