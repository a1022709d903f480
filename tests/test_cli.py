"""The command line, end to end: exit codes, outputs, cache, override, bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from derive.cli import main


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
    assert main(["derive", "pendulum", "--out", str(tmp_path), "-q"]) == 0
    assert "up to date" in capsys.readouterr().out
    assert main(["derive", "pendulum", "--out", str(tmp_path), "-q", "--force"]) == 0
    assert (folder / "derivation.json").read_bytes() == first  # deterministic
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging left


def test_failed_checks_refuse_but_write_report(tmp_path: Path, capsys) -> None:
    assert main(["derive", "planar_arm2", "--out", str(tmp_path), "-q"]) == 1
    err = capsys.readouterr().err
    assert "theorem_1" in err and "--allow-failed-checks" in err
    assert (tmp_path / "planar_arm2" / "derivation.md").is_file()
    assert not list((tmp_path / "planar_arm2").glob("*.c"))
    # Even with the override the arm has no cross-agent regressors: a typed error names them,
    # and the report (with the override recorded) is still there.
    assert (
        main(["derive", "planar_arm2", "--out", str(tmp_path), "-q", "--allow-failed-checks"]) == 2
    )
    assert "M2M1" in capsys.readouterr().err
    manifest = json.loads((tmp_path / "planar_arm2" / "manifest.json").read_text())
    assert "theorem_1" in manifest["override"]["allow_failed_checks"]
    assert not list((tmp_path / "planar_arm2").glob("*.c"))


def test_override_is_recorded_in_manifest_and_banners(tmp_path: Path, monkeypatch, capsys) -> None:
    import derive.derivation as derivation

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


def test_python_dash_m_derive() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "derive", "systems"], capture_output=True, text=True, check=True
    )
    assert "pendulum" in out.stdout
