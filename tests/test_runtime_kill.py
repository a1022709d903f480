"""SIGKILL ``python -m runtime simulate`` at spread moments, then recover / re-run: the output is
the old complete tree or the new complete tree, never a mix, and no temp folder is left."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_runtime_output import short_raw, write_toml

from elsync.derive.publish import checkpoint
from elsync.runtime import publish

# Checkpoints of runtime.output.write and runtime.publish (derive.publish.checkpoint: the run stops
# itself there, so the kill lands exactly there whatever the load), then plain delays after
# the start, as fractions of the measured duration of a complete run (extra coverage; they may
# land after the end on a loaded machine and are not required to kill).
STAGES = ["simulate:tmp-created", "simulate:figures", "publish:aside", "publish:swapped"]
DELAY_FRACTIONS = [0.2, 0.5, 0.8]
COMPLETE = {publish.MARKER, "metrics.json", "trajectories.npz"}


def _run(scen: Path, cwd: Path, pause: str | None = None, delay: float | None = None,
         figures: bool = False) -> int:
    env = {**os.environ, "MPLBACKEND": "Agg"}
    env.pop(checkpoint.VARIABLE, None)
    if pause:
        env[checkpoint.VARIABLE] = pause
    cmd = [sys.executable, "-m", "elsync", "simulate", str(scen), "--quiet"]
    if not figures:
        cmd.append("--no-figures")
    proc = subprocess.Popen(cmd, cwd=cwd, env=env, stderr=subprocess.PIPE, text=True)
    if pause:
        line = proc.stderr.readline()
        while line and not line.startswith("elsync: stopped at"):
            line = proc.stderr.readline()
        assert line.strip() == f"elsync: stopped at {pause}", line
    elif delay is not None:
        time.sleep(delay)
    else:
        return proc.wait(timeout=300)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    proc.stderr.close()
    return proc.returncode


def _state(out_root: Path) -> float | None:
    """t_final of the published tree (None when absent); asserts it is complete and alone."""
    target = out_root / "killme"
    names = sorted(p.name for p in out_root.iterdir()) if out_root.exists() else []
    assert all(n in ("killme", ".killme.lock") for n in names), names
    if not target.exists():
        return None
    assert COMPLETE <= {p.name for p in target.iterdir()}
    return json.loads((target / "metrics.json").read_text())["t_final"]


def test_kills_leave_old_or_new_tree(tmp_path: Path) -> None:
    old = write_toml(tmp_path / "old.toml", short_raw(0.2, name="killme"))
    new = write_toml(tmp_path / "new.toml", short_raw(0.3, name="killme"))
    out_root = tmp_path / "out"
    t0 = time.perf_counter()
    assert _run(old, tmp_path) == 0
    duration = time.perf_counter() - t0
    assert _state(out_root) == pytest.approx(0.2)
    tried = 0
    delays = [f * duration for f in DELAY_FRACTIONS]
    for k, moment in enumerate(STAGES + delays):
        src = new if k % 2 == 0 else old
        if isinstance(moment, str):
            rc = _run(src, tmp_path, pause=moment, figures=moment == "simulate:figures")
        else:
            rc = _run(src, tmp_path, delay=moment)
        tried += rc == -signal.SIGKILL
        target = out_root / "killme"
        with publish.locked(target):
            publish.recover(target)
        assert _state(out_root) in (pytest.approx(0.2), pytest.approx(0.3)), moment
    # every checkpoint is a kill (the delays are extra coverage)
    assert tried >= len(STAGES)
    assert _run(new, tmp_path) == 0
    assert _state(out_root) == pytest.approx(0.3)


def test_kill_then_cli_rerun_recovers(tmp_path: Path) -> None:
    """The CLI itself recovers on start: kill with the old tree aside, re-run, nothing left."""
    old = write_toml(tmp_path / "old.toml", short_raw(0.2, name="killme"))
    new = write_toml(tmp_path / "new.toml", short_raw(0.3, name="killme"))
    assert _run(old, tmp_path) == 0
    assert _run(new, tmp_path, pause="publish:aside") == -signal.SIGKILL
    assert not (tmp_path / "out" / "killme").exists()
    assert _run(new, tmp_path) == 0
    assert _state(tmp_path / "out") == pytest.approx(0.3)
