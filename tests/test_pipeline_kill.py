"""Real processes, real kills: SIGKILL ``derive spacecraft --force`` at named points (every
stage, inside the self-test, and both sides of the publishing rename), then re-run. Every time
the published tree must be complete and byte-identical to a fresh regeneration (old and new
trees are equal by determinism), no temporary folder may be left, and the re-run answers from
the cache. Each kill is placed by a checkpoint the child reports (``ELSYNC_STOP_AT``,
:mod:`derive.publish.checkpoint`: it stops itself there), not by a clock, so a loaded machine cannot
move a kill past the point it names.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

from elsync.derive.publish import checkpoint

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "generated" / "spacecraft"
CMD = [sys.executable, "-m", "elsync", "derive", "spacecraft"]
# The checkpoints a run is killed at (derive.publish.checkpoint).
KILL_POINTS = [
    "stage:dynamics", "stage:regressor_M2M1", "stage:theorems (full)", "stage:theorems (masked)",
    "stage:generate C",
    "stage:compile and self-test", "selftest:compiled", "selftest:examples", "selftest:golden",
    "stage:publish", "publish:aside", "publish:swapped",
]


def _tree(folder: Path) -> dict[str, bytes]:
    return {
        p.relative_to(folder).as_posix(): p.read_bytes() for p in folder.rglob("*") if p.is_file()
    }


def _kill_at(out: Path, point: str) -> bool:
    """Start a forced run that stops itself at ``point``, SIGKILL it there; True if it was
    stopped at the point (False: it ended without reaching it)."""
    env = {**os.environ, checkpoint.VARIABLE: point}
    proc = subprocess.Popen([*CMD, "--out", str(out), "--force"], cwd=ROOT, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    assert proc.stderr is not None
    reached = False
    for text in proc.stderr:
        if text.strip() == f"elsync: stopped at {point}":
            reached = True
            break
    try:
        os.killpg(proc.pid, signal.SIGKILL)  # the stopped run and any child it has
    except ProcessLookupError:
        pass
    proc.wait(timeout=60)
    return reached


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
    for line in KILL_POINTS:
        killed += _kill_at(out, line)
        again = subprocess.run([*CMD, "--out", str(out)], cwd=ROOT, capture_output=True,
                               text=True, timeout=600)
        assert again.returncode == 0, again.stderr
        assert "Traceback" not in again.stderr
        assert "up to date" in again.stdout, f"not answered from the cache after {line}"
        assert _tree(out / "spacecraft") == reference, f"tree changed after a kill at {line}"
        assert sorted(p.name for p in out.iterdir()) == ["spacecraft"], f"leftover at {line}"
    print(f"SIGKILL: {killed} of {len(KILL_POINTS)} runs killed at their checkpoint; every one "
          "left the complete tree")
    assert killed == len(KILL_POINTS), "a run ended without reaching its checkpoint"
    # Regenerate and diff: the survivor equals the committed tree (`make update-generated` if
    # this alone fails after a change of the derive code).
    assert reference == _tree(COMMITTED), "generated/spacecraft is stale"
