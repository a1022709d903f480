"""The command line, end to end: exit codes, outputs, cache, override, bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from elsync.derive.cli import main


def test_help_and_systems(capsys) -> None:
    with pytest.raises(SystemExit) as ex:
        main(["--help"])
    assert ex.value.code == 0
    assert "derive" in capsys.readouterr().out
    assert main(["systems"]) == 0
    out = capsys.readouterr().out
    for name in ("spacecraft", "spacecraft_mrp", "pendulum", "planar_arm2"):
        assert name in out


def test_unknown_system_lists_known(tmp_path: Path, capsys) -> None:
    assert main(["derive", "satellite", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "unknown system 'satellite'" in err and "spacecraft" in err
    assert not any(tmp_path.iterdir())


def test_derive_writes_and_caches(tmp_path: Path, capsys) -> None:
    assert main(["derive", "pendulum", "--out", str(tmp_path), "-q"]) == 0
    folder = tmp_path / "pendulum"
    assert (folder / "derivation.json").is_file() and (folder / "derivation.md").is_file()
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["override"] is None and "derivation.json" in manifest["files"]
    first = (folder / "derivation.json").read_bytes()
    capsys.readouterr()
    assert manifest["tool"] == "elsync" and manifest["complete"] is True
    assert manifest["library"] == "generated"
    assert main(["derive", "pendulum", "--out", str(tmp_path), "-q"]) == 0
    out = capsys.readouterr().out
    # Up to date: the check table is printed from the cache, in the derivation's order.
    assert "up to date" in out and "theorem_2" in out and "cached" in out
    assert out.index("M_symmetric") < out.index("theorem_1")
    # Forced again (the report suffices to show determinism; C determinism: test_generated).
    again = ["derive", "pendulum", "--out", str(tmp_path), "-q", "--force", "--no-codegen"]
    assert main(again) == 0
    assert (folder / "derivation.json").read_bytes() == first  # deterministic
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging, no lock


def test_failed_checks_refuse_but_write_report(tmp_path: Path, capsys) -> None:
    assert main(["derive", "planar_arm2", "--out", str(tmp_path), "-q"]) == 1
    captured = capsys.readouterr()
    assert "theorem_1" in captured.err and "--allow-failed-checks" in captured.err
    # The table names a one-line reason under each failed required check.
    assert "FAIL theorem_1" in captured.out and "reason:" in captured.out
    assert (tmp_path / "planar_arm2" / "derivation.md").is_file()
    assert not list((tmp_path / "planar_arm2").glob("*.c"))
    published = {p: p.read_bytes() for p in (tmp_path / "planar_arm2").rglob("*")}
    # Cached: the same verdict (exit 1) and the table again, without re-deriving.
    assert main(["derive", "planar_arm2", "--out", str(tmp_path), "-q"]) == 1
    assert "up to date" in capsys.readouterr().out
    assert {p: p.read_bytes() for p in (tmp_path / "planar_arm2").rglob("*")} == published
    # The arm has no cross-agent regressors (no follower law): the override publishes a
    # leaders-only library (tests/test_scenario_arm2.py checks it; a failed run's outputs
    # set aside: tests/test_pipeline.py).
    assert (
        main(["derive", "planar_arm2", "--out", str(tmp_path), "-q", "--allow-failed-checks"]) == 0
    )
    out = capsys.readouterr().out
    assert "LEADERS ONLY" in out and "M2M1" in out
    manifest = json.loads((tmp_path / "planar_arm2" / "manifest.json").read_text())
    assert "theorem_1" in manifest["override"]["allow_failed_checks"]
    assert manifest["complete"] is True and manifest["library"] == "generated"
    assert manifest["follower_absent"]["regressors"][0] == "M2M1"
    assert list((tmp_path / "planar_arm2").glob("*.c")) and not (tmp_path / "planar_arm2.failed"
                                                                 ).exists()


def test_override_is_recorded_in_manifest_and_banners(tmp_path: Path, monkeypatch, capsys) -> None:
    import elsync.derive.derivation as derivation

    # Make a check that fails for the spacecraft required, then override it.
    monkeypatch.setattr(derivation, "REQUIRED", derivation.REQUIRED + ("theorem_1_with_injection",))
    assert main(["derive", "spacecraft", "--out", str(tmp_path), "-q"]) == 1
    assert not list((tmp_path / "spacecraft").glob("*.c"))
    assert (
        main(["derive", "spacecraft", "--out", str(tmp_path), "-q", "--allow-failed-checks"]) == 0
    )
    folder = tmp_path / "spacecraft"
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["override"] == {"allow_failed_checks": ["theorem_1_with_injection"]}
    assert "theorem_1_with_injection" in (folder / "spacecraft.h").read_text().split("\n", 5)[1]
    assert "C library: generated" in capsys.readouterr().out


def test_broken_module_is_marked_by_systems(monkeypatch, capsys) -> None:
    from elsync.derive import systems
    from elsync.derive.errors import SystemFileError

    real = systems.load

    def load(name: str):
        if name == "pendulum":
            raise SystemFileError("pendulum.py", "syntax error: invalid syntax", 3)
        return real(name)

    monkeypatch.setattr(systems, "load", load)
    assert main(["systems"]) == 0
    out = capsys.readouterr().out
    assert "pendulum         BROKEN: system module pendulum.py:3" in out
    assert "spacecraft" in out and "rigid" in out.lower()


def test_real_broken_modules_in_the_registry(tmp_path: Path, monkeypatch, capsys) -> None:
    """Modules with a syntax error or raising on import, found by the registry's own import."""
    from elsync.derive import systems

    (tmp_path / "zz_syntax.py").write_text("import sympy\n\nq = (\n")
    (tmp_path / "zz_raises.py").write_text("import sympy\nDESCRIPTION = 'x'\n1 / 0\n")
    monkeypatch.setattr(systems, "__path__", [*systems.__path__, str(tmp_path)])
    monkeypatch.setattr(systems, "FOLDER", tmp_path)
    assert main(["systems"]) == 0
    out = capsys.readouterr().out
    assert "zz_syntax        BROKEN: system module" in out and "zz_syntax.py:3: syntax error" in out
    assert "zz_raises.py:3: raised ZeroDivisionError" in out
    assert "spacecraft " in out and "pendulum " in out
    assert main(["derive", "zz_raises", "--out", str(tmp_path / "gen"), "-q"]) == 2
    err = capsys.readouterr().err
    assert "zz_raises.py:3: raised ZeroDivisionError" in err and "Traceback" not in err
    assert not (tmp_path / "gen").exists()
    assert "derive.systems.zz_raises" not in __import__("sys").modules


def test_python_dash_m_derive() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "elsync", "systems"], capture_output=True, text=True, check=True
    )
    assert "pendulum" in out.stdout


def _make(*args: str) -> subprocess.CompletedProcess:
    """Run make in the checkout without rebuilding the venv (the test runs inside it)."""
    root = Path(__file__).resolve().parents[1]
    return subprocess.run(["make", "-s", "-o", ".venv/.installed-stamp", *args], cwd=root,
                          capture_output=True, text=True, timeout=300,
                          env={k: v for k, v in __import__("os").environ.items()
                               if not k.startswith("MAKE")})


def test_make_variables_are_quoted_and_validated(tmp_path: Path) -> None:
    marker = tmp_path / "pwned"
    for value in (f"x; touch {marker}", f"$(shell touch {marker})", f"x`touch {marker}`",
                  f"x$$(touch {marker})", "it's"):
        res = _make("derive", f"SYSTEM={value}")
        assert res.returncode == 2, (value, res.stdout, res.stderr)
        assert "elsync: error: system " in res.stderr and "Traceback" not in res.stderr
        res = _make("pil-golden", f"SYSTEM={value}")
        assert res.returncode == 2 and "SYSTEM must be a system name" in res.stderr
    assert not marker.exists()
    res = _make("derive", "ALLOW_FAILED_CHECKS=yes")
    assert res.returncode == 2 and "ALLOW_FAILED_CHECKS must be 0 or 1" in res.stderr


def test_make_derive_passes_a_file_and_the_options_quoted() -> None:
    res = _make("-n", "derive", "SYSTEM=/some where/my_arm.py", "OUT=/a b", "ALLOW_FAILED_CHECKS=1")
    assert res.returncode == 0, res.stderr
    assert "--allow-failed-checks" in res.stdout and "--out '/a b'" in res.stdout
    assert res.stdout.rstrip().endswith("-- '/some where/my_arm.py'")


def test_make_help_names_every_target() -> None:
    res = _make("help")
    assert res.returncode == 0
    names = [line.split()[0] for line in res.stdout.splitlines() if line.strip()]
    for target in ("derive", "test", "systems", "check-generated", "simulate", "embedded"):
        assert target in names
    assert "Makefile" not in names


def test_a_users_file_named_like_a_shipped_system_cannot_replace_its_tree(tmp_path) -> None:
    """`make derive SYSTEM=path/to/spacecraft.py` once replaced generated/spacecraft with the
    user's tree (issue 23): refused at the default output, naming both; elsewhere it works."""
    import shutil
    import subprocess
    import sys

    from elsync.derive import pipeline

    user = tmp_path / "spacecraft.py"
    shutil.copy(pipeline.ROOT / "derive" / "systems" / "spacecraft.py", user)
    committed = pipeline.ROOT / "generated" / "spacecraft"
    before = {p: p.read_bytes() for p in committed.rglob("*") if p.is_file()}
    p = subprocess.run([sys.executable, "-m", "elsync", "derive", str(user), "-q"],
                       cwd=pipeline.ROOT, capture_output=True, text=True, timeout=600)
    assert p.returncode == 2 and "registered system derive/systems/spacecraft.py" in p.stderr
    assert str(user) in p.stderr and "Traceback" not in p.stderr
    assert {p: p.read_bytes() for p in committed.rglob("*") if p.is_file()} == before
    assert main(["derive", str(user), "--out", str(tmp_path / "mine"), "-q",
                 "--no-codegen"]) == 0
