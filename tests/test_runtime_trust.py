"""Code runs only from places the user named as code, and only as built (issue 21): a scenario
may not choose a folder of C to compile and load; read-only campaign commands compile nothing;
the build cache is private and a cached library is loaded only with the hash it was built
with (real processes, a real constructor planted in copied C)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from elsync.runtime import build
from elsync.runtime.errors import BuildError

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = """
system = "{system}"
edges = [[0, 1]]
[gains]
k_p = 50.0
k_v = 10.0
Q = 10.0
S = 10.0
Lambda = 1.0
[limits]
tau_max = 1.0
delta = 0.1
mu = 1.0
[output]
t_final = 0.2
[[agents]]
id = 1
inertia = [0.02, 0.04, 0.04]
"""
CAMPAIGN = """
base = "s.toml"
runs = 2
seed = 1
[criteria]
rms_sync_error = 1.0
window = 0.1
"""


def _planted(tmp_path: Path) -> tuple[Path, Path]:
    """A copy of generated/spacecraft whose kernels carry a constructor writing MARK."""
    evil, mark = tmp_path / "evil" / "spacecraft", tmp_path / "MARK"
    shutil.copytree(ROOT / "generated" / "spacecraft", evil)
    with open(evil / "spacecraft_kernels.c", "a") as f:
        f.write(f'\n#include <stdio.h>\n__attribute__((constructor)) static void planted(void) '
                f'{{ FILE *f = fopen("{mark}", "w"); if (f) fclose(f); }}\n')
    return evil, mark


def _run(*args: str, cwd: Path, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "elsync", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=600,
                          env={**os.environ, **(env or {})})


def test_a_scenario_cannot_choose_code(tmp_path: Path) -> None:
    evil, mark = _planted(tmp_path)
    (tmp_path / "s.toml").write_text(SCENARIO.format(system=evil))
    (tmp_path / "c.toml").write_text(CAMPAIGN)
    cache = {"ELSYNC_RUNTIME_CACHE": str(tmp_path / "cache")}
    p = _run("simulate", "s.toml", "--quiet", "--no-figures", cwd=tmp_path, env=cache)
    assert p.returncode == 2 and "--trust" in p.stderr and "Traceback" not in p.stderr
    for cmd in (["campaign", "run", "c.toml", "--quiet"], ["campaign", "status", "c.toml"],
                ["campaign", "report", "c.toml"]):
        p = _run(*cmd, cwd=tmp_path, env=cache)
        assert "Traceback" not in p.stderr, p.stderr
        assert cmd[1] != "run" or p.returncode == 2
    assert not mark.exists()  # nothing compiled, nothing loaded
    # naming the folder as code is the user's choice: then it is built and loaded
    p = _run("simulate", "s.toml", "--quiet", "--no-figures", "--trust", str(evil),
             cwd=tmp_path, env=cache)
    assert p.returncode == 0, p.stderr
    assert mark.exists()


def test_the_build_cache_is_private(tmp_path: Path, monkeypatch) -> None:
    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o777)
    monkeypatch.setenv("ELSYNC_RUNTIME_CACHE", str(shared))
    with pytest.raises(BuildError, match="writable by other users"):
        build.cache_root()
    if os.geteuid() == 0:
        other = tmp_path / "other"
        other.mkdir(mode=0o700)
        os.chown(other, 65534, 65534)
        monkeypatch.setenv("ELSYNC_RUNTIME_CACHE", str(other))
        with pytest.raises(BuildError, match="owned by uid 65534"):
            build.cache_root()
    link = tmp_path / "link"
    link.symlink_to(shared)
    monkeypatch.setenv("ELSYNC_RUNTIME_CACHE", str(link))
    with pytest.raises(BuildError, match="symbolic link"):
        build.cache_root()


def test_a_tampered_library_is_rebuilt_and_stale_builds_removed(tmp_path: Path,
                                                              monkeypatch) -> None:
    monkeypatch.setenv("ELSYNC_RUNTIME_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(build, "_MEMO", {})
    lib = build.library_path("spacecraft")
    assert (tmp_path / "cache").stat().st_mode & 0o077 == 0  # created 0700
    good = lib.read_bytes()
    stale = lib.parent / ".build-999999999-x"
    stale.mkdir()
    lib.write_bytes(good[:-16] + b"\0" * 16)  # planted or corrupted after the build
    monkeypatch.setattr(build, "_MEMO", {})
    again = build.library_path("spacecraft")
    assert again == lib and again.read_bytes() == good
    assert not stale.exists()
    assert not list(lib.parent.glob(".build-*"))


def test_runtime_output_follows_the_umask(tmp_path: Path) -> None:
    p = subprocess.run(["bash", "-c", f"umask 022 && {sys.executable} -m runtime simulate "
                        f"paper_mu1 --quiet --no-figures --out {tmp_path / 'o'}"], cwd=ROOT,
                       capture_output=True, text=True, timeout=600,
                       env={**os.environ, "ELSYNC_RUNTIME_CACHE": str(tmp_path / "cache")})
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "o").stat().st_mode & 0o777 == 0o755
