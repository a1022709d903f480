"""``--precision double|float|both`` (issue 23): the builds a generated library ships, recorded
in the manifest and layout.json, read by the Makefile, the headers, the self-test, the cache,
the tree check and the runtime (derive/precision.py)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from elsync.derive import pipeline, precision, systems, treecheck
from elsync.derive.codegen import selftest, toolchain
from elsync.derive.codegen.errors import SelftestError
from elsync.derive.derivation import derive
from elsync.derive.errors import PrecisionError
from elsync.runtime import build
from elsync.runtime.errors import BuildError

SYSTEM = "pendulum"
FILES = {"double": "pendulum_kernels.c", "float": "pendulum_kernels_f32.c"}


@pytest.fixture(scope="module")
def der():
    return derive(systems.load(SYSTEM))


@pytest.fixture(scope="module")
def trees(der, tmp_path_factory):
    """One published tree per choice."""
    out = {}
    for choice in precision.PRECISIONS:
        root = tmp_path_factory.mktemp(f"prec_{choice}")
        res = pipeline.run(SYSTEM, root, derivation=der, precision=choice)
        assert res.library == "generated"
        assert res.selftest["builds"] == list(precision.variants(choice))
        out[choice] = res.folder
    return out


@pytest.mark.parametrize("choice", precision.PRECISIONS)
def test_the_tree_ships_exactly_the_chosen_builds(trees, choice, tmp_path):
    folder = trees[choice]
    want = precision.variants(choice)
    for b, name in FILES.items():
        assert (folder / name).is_file() == (b in want), name
    layout = json.loads((folder / "layout.json").read_text())
    manifest = json.loads((folder / "manifest.json").read_text())
    assert layout["precisions"] == list(want) and precision.of_layout(layout) == want
    assert manifest["precision"] == choice
    for b, name in FILES.items():
        assert (name in manifest["files"]) == (b in want), name
    subprocess.run(["make", "-s", "-C", str(folder), f"BUILD={tmp_path}",
                    f"CC={toolchain.cc()}"], check=True, capture_output=True)
    built = {p.name for p in tmp_path.iterdir()}
    for b in precision.BUILDS:
        assert (precision.archive(SYSTEM, b) in built) == (b in want)
        assert (precision.stem("example", b) in built) == (b in want)


def test_a_double_only_header_refuses_the_float_define(trees, tmp_path):
    folder = trees["double"]
    proc = subprocess.run([toolchain.cc(), "-std=c99", "-DPENDULUM_FLOAT32", "-I", str(folder),
                           "-c", str(folder / "pendulum.c"), "-o", str(tmp_path / "x.o")],
                          capture_output=True, text=True)
    assert proc.returncode != 0
    assert "pendulum_has_no_float_build_derive_with_precision_float" in proc.stderr
    ok = subprocess.run([toolchain.cc(), "-std=c99", "-I", str(folder), "-c",
                         str(folder / "pendulum.c"), "-o", str(tmp_path / "y.o")],
                        capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr


def test_a_float_only_tree_is_refused_by_the_double_consumers(trees):
    folder = trees["float"]
    with pytest.raises(BuildError, match="--precision float.*the simulation runtime|"
                       "the simulation runtime needs the double build"):
        build.library_path(SYSTEM, folder)
    with pytest.raises(BuildError, match="needs the double build"):
        build.flight_library(SYSTEM, "double", folder)
    assert build.flight_library(SYSTEM, "float", folder).is_file()
    with pytest.raises(BuildError, match="needs the float build"):
        build.flight_library(SYSTEM, "float", trees["double"])


def test_a_float_only_self_test_needs_the_double_reference(trees):
    from conftest import casadi_kernels

    with pytest.raises(SelftestError, match="double kernels' source as the reference"):
        selftest(trees["float"], casadi_kernels(SYSTEM))
    figures = selftest(trees["double"])
    assert figures["builds"] == ["double"] and "float_max_rel" not in figures


def test_the_cache_and_the_tree_check_keep_the_choice(der, trees):
    root = trees["double"].parent
    again = pipeline.run(SYSTEM, root, derivation=der, precision="double")
    assert again.cached
    assert treecheck.check(trees["double"]) == []  # regenerated --precision double
    other = pipeline.run(SYSTEM, root, derivation=der, precision="both")
    assert not other.cached and (root / SYSTEM / FILES["float"]).is_file()
    assert json.loads((root / SYSTEM / "manifest.json").read_text())["precision"] == "both"


def test_an_unknown_choice_is_a_typed_error(der, tmp_path):
    with pytest.raises(PrecisionError, match="'quad': expected one of both, double, float"):
        pipeline.run(SYSTEM, tmp_path, derivation=der, precision="quad")
    assert not any(tmp_path.iterdir())
    proc = subprocess.run([sys.executable, "-m", "elsync", "derive", SYSTEM, "--out",
                           str(tmp_path), "--precision", "quad"], capture_output=True, text=True)
    assert proc.returncode == 2 and "invalid choice: 'quad'" in proc.stderr
    assert "Traceback" not in proc.stderr
    with pytest.raises(PrecisionError, match="layout.json precisions"):
        precision.of_layout({"precisions": ["half"]})


def test_old_trees_without_the_key_ship_both():
    assert precision.of_layout({}) == precision.BUILDS
    assert pipeline.recorded_precision({}) == "both"
    for name in ("spacecraft", "spacecraft_full"):
        doc = json.loads((Path(pipeline.ROOT) / "generated" / name / "layout.json").read_text())
        assert precision.of_layout(doc) == precision.BUILDS
