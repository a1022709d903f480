"""Real processes, real kills: SIGKILL ``derive spacecraft --force`` at spread moments (one per
stage, several inside compile/self-test and at publish), then re-run. Every time the published
tree must be complete and byte-identical to a fresh regeneration (old and new trees are equal by
determinism), no temporary folder may be left, and the re-run answers from the cache.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "generated" / "spacecraft"
CMD = [sys.executable, "-m", "derive", "derive", "spacecraft"]
# (progress line to wait for, extra delay in seconds) -> the moment of the kill.
KILL_POINTS = [
    ("dynamics", 0.0),
    ("regressor_M2M1", 0.0),
    ("theorem_1", 0.05),
    ("generate C", 0.2),
    ("compile and self-test", 0.0),
    ("compile and self-test", 1.0),
    ("compile and self-test", 3.0),
    ("publish", 0.0),
    ("publish", 0.002),
]


def _tree(folder: Path) -> dict[str, bytes]:
    return {
        p.relative_to(folder).as_posix(): p.read_bytes() for p in folder.rglob("*") if p.is_file()
    }


def _kill_at(out: Path, line: str, delay: float) -> bool:
    """Start a forced run, SIGKILL it ``delay`` s after progress line ``line``; True if killed
    before it finished on its own."""
    proc = subprocess.Popen([*CMD, "--out", str(out), "--force"], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    assert proc.stderr is not None
    for text in proc.stderr:
        if text.rstrip().endswith(f"] {line}") or f"] {line} " in text:
            break
    if delay:
        time.sleep(delay)
    finished = proc.poll() is not None
    try:
        os.killpg(proc.pid, signal.SIGKILL)  # the run and its compilers
    except ProcessLookupError:
        finished = True  # the whole group had already exited: not a kill
    proc.wait(timeout=60)
    return not finished


def test_sigkill_at_spread_moments_keeps_a_complete_tree(tmp_path: Path) -> None:
    out = tmp_path / "gen"
    out.mkdir()
    shutil.copytree(COMMITTED, out / "spacecraft")  # an old complete tree
    # A complete run (from the cache when the committed tree is current): the reference every
    # kill must leave.
    fresh = subprocess.run([*CMD, "--out", str(out), "-q"], cwd=ROOT,
                           capture_output=True, text=True, timeout=600)
    assert fresh.returncode == 0, fresh.stderr
    reference = _tree(out / "spacecraft")
    killed = 0
    for line, delay in KILL_POINTS:
        killed += _kill_at(out, line, delay)
        again = subprocess.run([*CMD, "--out", str(out)], cwd=ROOT, capture_output=True,
                               text=True, timeout=600)
        assert again.returncode == 0, again.stderr
        assert "Traceback" not in again.stderr
        assert _tree(out / "spacecraft") == reference, f"tree changed after a kill at {line}"
        assert sorted(p.name for p in out.iterdir()) == ["spacecraft"], f"leftover at {line}"
    print(f"SIGKILL: {killed} of {len(KILL_POINTS)} runs killed before their end; every one "
          "left the complete tree")
    assert killed >= 8, f"only {killed} of {len(KILL_POINTS)} runs were killed before the end"
    # Regenerate and diff: the survivor equals the committed tree (`make update-generated` if
    # this alone fails after a change of the derive code).
    assert reference == _tree(COMMITTED), "generated/spacecraft is stale"
