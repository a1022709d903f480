"""The pipeline's publishing contract with real files: whole trees or nothing, only elsync's
folders replaced, typed errors for output and OS problems, systems from files, no tracebacks."""

from __future__ import annotations

import errno
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from elsync.derive import pipeline
from elsync.derive.cli import main
from elsync.derive.publish import provenance

ROOT = Path(__file__).resolve().parents[1]


def _tree(folder: Path) -> dict[str, bytes]:
    return {
        p.relative_to(folder).as_posix(): p.read_bytes() for p in folder.rglob("*") if p.is_file()
    }


@pytest.fixture(scope="module")
def pendulum_tree(tmp_path_factory) -> Path:
    """One complete pendulum tree (report + self-tested C), derived once for this module.

    It runs as if started by `make derive SYSTEM=`: the caller's MAKEFLAGS would empty the
    generated Makefile's SYSTEM in the self-test's sub-make; the CLI must isolate it.
    """
    out = tmp_path_factory.mktemp("pend")
    saved = os.environ.get("MAKEFLAGS")
    os.environ["MAKEFLAGS"] = "-- SYSTEM="
    try:
        assert main(["derive", "pendulum", "--out", str(out), "-q"]) == 0
    finally:
        os.environ.pop("MAKEFLAGS", None)
        if saved is not None:
            os.environ["MAKEFLAGS"] = saved
    return out / "pendulum"


@pytest.fixture()
def out(tmp_path: Path, pendulum_tree: Path) -> Path:
    """An output root holding a copy of the complete pendulum tree."""
    shutil.copytree(pendulum_tree, tmp_path / "pendulum")
    return tmp_path


def _dots(out: Path) -> list[str]:
    return sorted(p.name for p in out.iterdir() if p.name.startswith("."))


def test_report_only_run_does_not_pass_for_a_library(out: Path, capsys) -> None:
    """derive X; derive X --no-codegen --force; derive X: the third run regenerates the C."""
    full = _tree(out / "pendulum")
    assert main(["derive", "pendulum", "--out", str(out), "-q", "--no-codegen", "--force"]) == 0
    data = json.loads((out / "pendulum" / "manifest.json").read_text())
    assert data["library"] == "skipped" and not list((out / "pendulum").glob("*.c"))
    capsys.readouterr()
    assert main(["derive", "pendulum", "--out", str(out), "-q"]) == 0
    assert "up to date" not in capsys.readouterr().out
    assert _tree(out / "pendulum") == full
    assert _dots(out) == []


def test_up_to_date_needs_every_listed_output_intact(out: Path, capsys) -> None:
    (out / "pendulum" / "pendulum.c").write_text("tampered")
    assert main(["derive", "pendulum", "--out", str(out), "-q", "--no-codegen"]) == 0
    assert "up to date" not in capsys.readouterr().out  # re-derived (report only requested)
    data = json.loads((out / "pendulum" / "manifest.json").read_text())
    incomplete = dict(data, complete=False)
    (out / "pendulum" / "manifest.json").write_text(json.dumps(incomplete))
    assert pipeline._up_to_date(out / "pendulum", data["input_hash"], False, False) is None


def test_failing_compiler_keeps_the_previous_tree(out: Path, monkeypatch, capsys) -> None:
    before = _tree(out / "pendulum")
    monkeypatch.setenv("CC", "false")
    assert main(["derive", "pendulum", "--out", str(out), "-q", "--force"]) == 2
    err = capsys.readouterr().err
    assert "self-test" in err and "compile" in err and "Traceback" not in err
    assert f"{out / 'pendulum.failed'}" in err  # the CLI names where the failed run's report is
    assert _tree(out / "pendulum") == before
    failed = json.loads((out / "pendulum.failed" / "manifest.json").read_text())
    assert failed["complete"] is False and (out / "pendulum.failed" / "derivation.md").is_file()
    assert _dots(out) == []
    # The next good run publishes and removes the failed run's folder.
    monkeypatch.delenv("CC")
    assert main(["derive", "pendulum", "--out", str(out), "-q"]) == 0
    assert not (out / "pendulum.failed").exists()


@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EROFS, errno.EACCES])
def test_os_errors_are_typed_and_keep_the_old_tree(out: Path, monkeypatch, capsys, code) -> None:
    """A full disk or read-only folder (simulated: we run as root) while writing outputs."""
    before = _tree(out / "pendulum")
    real = provenance.write_manifest

    def failing(folder: Path, data: dict) -> None:
        if data.get("complete"):
            raise OSError(code, os.strerror(code), str(folder / "manifest.json"))
        real(folder, data)

    monkeypatch.setattr(pipeline, "write_manifest", failing)
    assert main(["derive", "pendulum", "--out", str(out), "-q", "--no-codegen", "--force"]) == 2
    err = capsys.readouterr().err
    assert os.strerror(code) in err and "Traceback" not in err
    assert _tree(out / "pendulum") == before
    assert _dots(out) == []


def test_unwritable_output_root_is_typed(tmp_path: Path, monkeypatch, capsys) -> None:
    import tempfile

    def refuse(*a, **k):
        raise OSError(errno.EROFS, "Read-only file system", str(tmp_path))

    monkeypatch.setattr(tempfile, "mkdtemp", refuse)
    assert main(["derive", "pendulum", "--out", str(tmp_path), "-q", "--no-codegen"]) == 2
    assert "Read-only file system" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_user_folder_is_refused_and_user_files_are_kept(out: Path, capsys) -> None:
    user = out / "spacecraft"
    user.mkdir()
    (user / "notes.txt").write_text("mine")
    assert main(["derive", "spacecraft", "--out", str(out), "-q", "--no-codegen"]) == 2
    err = capsys.readouterr().err
    assert str(user) in err and "not written by elsync" in err
    assert _tree(user) == {"notes.txt": b"mine"}
    # Inside an elsync folder, the user's files survive a regeneration.
    (out / "pendulum" / "notes.txt").write_text("mine too")
    (out / "pendulum" / "build").mkdir()
    (out / "pendulum" / "build" / "x.o").write_bytes(b"\0")
    assert main(["derive", "pendulum", "--out", str(out), "-q", "--no-codegen", "--force"]) == 0
    assert (out / "pendulum" / "notes.txt").read_text() == "mine too"
    assert (out / "pendulum" / "build" / "x.o").read_bytes() == b"\0"


def test_out_problems_are_typed(tmp_path: Path, capsys) -> None:
    (tmp_path / "file").write_text("x")
    for bad in (tmp_path / "file", tmp_path / "file" / "sub"):
        assert main(["derive", "pendulum", "--out", str(bad), "-q"]) == 2
        err = capsys.readouterr().err
        assert str(bad) in err and "Traceback" not in err
    (tmp_path / "gen").mkdir()
    (tmp_path / "gen" / "pendulum").write_text("a file where the folder goes")
    assert main(["derive", "pendulum", "--out", str(tmp_path / "gen"), "-q"]) == 2
    assert "not a folder" in capsys.readouterr().err


def test_stale_temporary_folders_are_cleaned(out: Path) -> None:
    (out / ".pendulum.staging-abc").mkdir()
    (out / ".pendulum.staging-abc" / "x.c").write_text("half")
    (out / ".pendulum.old-1234").mkdir()
    assert main(["derive", "pendulum", "--out", str(out), "-q"]) == 0
    assert _dots(out) == []


PEND = """
import sympy as sp
DESCRIPTION = "user pendulum"
q = (sp.Symbol("th", real=True),)
qd = (sp.Symbol("w", real=True),)
parameters = sp.symbols("a b", positive=True)
lagrangian = parameters[0] * qd[0] ** 2 / 2 + parameters[1] * sp.cos(q[0])
nominal = {parameters[0]: 1, parameters[1]: 2}
LABELS = {"q": ["angle"], "qd": ["rate"]}
UNITS = {"q": ["rad"], "qd": ["rad/s"]}
"""


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "elsync", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=600, env={**os.environ,
                                                       "PYTHONPATH": str(ROOT)})


def test_system_from_a_file_outside_the_package(tmp_path: Path) -> None:
    (tmp_path / "my_pend.py").write_text(PEND)
    res = _cli("derive", "my_pend.py", "--out", "gen", "--no-codegen", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    data = json.loads((tmp_path / "gen" / "my_pend" / "manifest.json").read_text())
    assert "system:my_pend.py" in data["inputs"]
    assert not any(k.startswith("derive/systems/") and "__init__" not in k for k in data["inputs"])
    assert str(tmp_path) not in (tmp_path / "gen" / "my_pend" / "manifest.json").read_text()
    assert "] dynamics" in res.stderr  # progress lines without a terminal


HOSTILE = {
    "notes.txt": ("x = 1\n", "is not a Python file"),
    "missing.py": (None, "does not exist"),
    "syntax_bad.py": ("import sympy\nq = (\n", "syntax_bad.py:2: syntax error"),
    "raises.py": ("import sympy\n\n\nraise RuntimeError('boom')\n",
                  "raises.py:4: raised RuntimeError: boom"),
    "exits.py": ("import sys\nsys.exit(3)\n", "exits.py:2: raised SystemExit"),
    "my-arm.py": ("x = 1\n", "must be a C identifier"),
    "int.py": ("x = 1\n", "is a C keyword"),
    "strut.py": ("x = 1\n", "reserved by the C standard"),
    "nofields.py": ("x = 1\n", "field 'DESCRIPTION' is missing"),
}


@pytest.mark.parametrize("name", sorted(HOSTILE))
def test_bad_system_files_are_typed_errors(tmp_path: Path, name: str) -> None:
    text, message = HOSTILE[name]
    if text is not None:
        (tmp_path / name).write_text(text)
    res = _cli("derive", f"./{name}", "--out", "gen", cwd=tmp_path)
    assert res.returncode == 2, res.stderr
    assert message in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "gen").exists() or not any((tmp_path / "gen").iterdir())


@pytest.mark.parametrize("name", ["x; echo INJECTED", "../etc", "", "Spacecraft", "a b"])
def test_bad_system_names_are_typed_errors(tmp_path: Path, name: str, capsys) -> None:
    assert main(["derive", name, "--out", str(tmp_path), "-q"]) == 2
    err = capsys.readouterr().err
    assert "error:" in err
    assert list(tmp_path.iterdir()) == []


def _mount_tmpfs(where: Path, kib: int) -> bool:
    where.mkdir()
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={kib}k", "tmpfs", str(where)],
                         capture_output=True, text=True)
    return res.returncode == 0


def _umount(where: Path) -> None:
    subprocess.run(["umount", str(where)], capture_output=True)


def test_real_full_disk_and_read_only_folder_keep_the_old_tree(
    tmp_path: Path, pendulum_tree: Path, capsys
) -> None:
    """A small tmpfs that holds the old tree but not a second one, then remounted read-only."""
    size = sum(p.stat().st_size for p in pendulum_tree.rglob("*") if p.is_file()) // 1024
    disk = tmp_path / "disk"
    if not _mount_tmpfs(disk, size + 256):
        pytest.skip("cannot mount a tmpfs here (needs root / CAP_SYS_ADMIN); the simulated "
                    "OSError tests cover the typed errors")
    try:
        shutil.copytree(pendulum_tree, disk / "pendulum")
        before = _tree(disk / "pendulum")
        assert main(["derive", "pendulum", "--out", str(disk), "-q", "--force"]) == 2
        err = capsys.readouterr().err
        assert "No space left on device" in err and "Traceback" not in err
        assert _tree(disk / "pendulum") == before
        assert _dots(disk) == []
        subprocess.run(["mount", "-o", "remount,ro", str(disk)], check=True)
        assert main(["derive", "pendulum", "--out", str(disk), "-q", "--force"]) == 2
        err = capsys.readouterr().err
        assert "not writable" in err and str(disk) in err
        assert _tree(disk / "pendulum") == before
    finally:
        _umount(disk)
