"""Run-time validation under ASan/UBSan: every bad input gives its status, zero torque and
bit-identical estimates (tests/c/harness_bad_inputs.c), double and float builds."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from elsync.derive import systems
from elsync.derive.codegen import generate, toolchain
from elsync.derive.derivation import derive

HARNESS = Path(__file__).parent / "c" / "harness_bad_inputs.c"
FLAGS = ["gcc", *toolchain.STRICT, "-g", "-O1",
         "-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer"]


@pytest.fixture(scope="module", params=("spacecraft", "pendulum"))
def folder(request, tmp_path_factory):
    name = request.param
    out = tmp_path_factory.mktemp(f"h_{name}") / name
    generate(derive(systems.load(name)), out, [])
    return out


@pytest.mark.parametrize("single", [False, True])
def test_bad_inputs_under_sanitizers(folder, single, tmp_path):
    name = folder.name
    S = name.upper()
    kern = folder / f"{name}_kernels{'_f32' if single else ''}.c"
    exe = tmp_path / "harness"
    extra = [f"-D{S}_FLOAT32"] if single else []
    cmd = [*FLAGS, *extra, f"-DSYS={name}", f"-DSYSU={S}", "-I", str(folder), str(HARNESS),
           str(folder / f"{name}.c"), str(kern), "-lm", "-o", str(exe)]
    build = subprocess.run(cmd, capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    run = subprocess.run([str(exe)], capture_output=True, text=True,
                         env={"ASAN_OPTIONS": "detect_leaks=1", "UBSAN_OPTIONS": "halt_on_error=1"})
    assert run.returncode == 0, run.stdout[-4000:] + run.stderr[-4000:]
    assert " 0 failures" in run.stdout
    checks = int(run.stdout.split()[-4])
    assert checks > 1000
