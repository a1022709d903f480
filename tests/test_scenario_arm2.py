"""The 2-link arm network on a leaders-only library (issue 10 item 4). planar_arm2's cross-agent
regressor M2M1 provably has no finite linear-in-parameters form (finding 7), so no follower law
exists: without the override ``elsync derive`` publishes the report alone (exit 1) and says
that the override gives a leaders-only library; with ``--allow-failed-checks`` it publishes
one (layout.json ``"follower": null`` naming the missing regressors, no follower C at all).
``arm2_network`` (4 leaders) runs on it and synchronizes; a follower edge is a typed
LeadersOnlyError naming M2M1 and the edge, through the Python API and the command line (exit 2,
no traceback), and the C runtime refuses a follower on its own. Both derivations take about
10 s of CPU; the 60 s simulation about 0.1 s once the runtime is compiled."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from elsync.runtime import errors as E
from elsync.runtime import native, simulate
from elsync.runtime.cli import main
from elsync.runtime.system import load_system

ROOT = Path(__file__).resolve().parents[1]
FOLLOWER_GRAPH = [[0, 1], [0, 2], [1, 3], [2, 4]]  # the paper's shape: 2 leaders, 2 followers
# Stated bound of "synchronizes": RMS error over the metrics window below 0.01 rad per agent
# (a leader's sync error is against its own hedged reference copy x_m).
SYNC_BOUND = 1e-2


def _derive(out: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "elsync", "derive", "planar_arm2", "--out",
                           str(out), *extra], cwd=ROOT, capture_output=True, text=True,
                          timeout=900)


@pytest.fixture(scope="session")
def arm2_report(tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    """planar_arm2 derived without the override: the report alone."""
    out = tmp_path_factory.mktemp("gen_report")
    return out / "planar_arm2", _derive(out, "-q")


@pytest.fixture(scope="session")
def arm2_lib(tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    """planar_arm2 derived with the recorded override: a leaders-only library."""
    out = tmp_path_factory.mktemp("gen_lib")
    return out / "planar_arm2", _derive(out, "--allow-failed-checks")


def test_derive_without_override_points_to_the_leaders_only_library(arm2_report) -> None:
    folder, res = arm2_report
    assert res.returncode == 1, res.stderr
    assert "M2M1 (no finite form)" in res.stderr
    assert "follower law cannot exist" in res.stderr and "leaders-only library" in res.stderr
    assert "not even with" not in res.stderr
    assert (folder / "derivation.md").is_file() and not (folder / "layout.json").exists()


def test_override_publishes_a_leaders_only_library(arm2_lib) -> None:
    folder, res = arm2_lib
    assert res.returncode == 0, res.stderr
    assert "LEADERS ONLY" in res.stdout and "M2M1" in res.stdout
    lay = json.loads((folder / "layout.json").read_text())
    assert lay["follower"] is None and lay["kernels"]["ideal_follower"] is None
    absent = lay["follower_absent"]
    assert absent["regressors"][0] == "M2M1" and "no finite linear-in-parameters form" in \
        absent["reason"]
    assert [m["name"] for m in lay["leader"]["members"]][-3:] == ["K_tau", "qm", "qdm"]
    man = json.loads((folder / "manifest.json").read_text())
    assert man["library"] == "generated" and man["follower_absent"] == absent
    assert "regressor_M2M1" in man["override"]["allow_failed_checks"]
    hdr = (folder / "planar_arm2.h").read_text()
    assert "#define PLANAR_ARM2_LEADERS_ONLY 1" in hdr and "LEADERS ONLY" in hdr
    for name in ("planar_arm2.h", "planar_arm2.c", "planar_arm2_kernels.c", "example.c"):
        code = re.sub(r"/\*.*?\*/", "", (folder / name).read_text(), flags=re.S)
        assert "follower" not in code, name  # no follower type, kernel or entry point
    assert sorted(p.stem for p in (folder / "golden").glob("*.txt")) == [
        "bound_finish", "bound_newton", "bound_start", "ideal_leader", "leader_control_rates",
        "mass_matrix", "plant"]
    info = load_system(folder)
    assert info.leaders_only and info.follower == () and info.n_follower == 0
    assert info.follower_missing == tuple(absent["regressors"])


def test_leader_kernels_back_to_back(arm2_lib, tmp_path: Path) -> None:
    """The published C against its golden vectors (CasADi outputs), bit for bit, every kernel;
    the archive's symbols (test_codegen_b2b also checks fresh vectors and the SymPy laws)."""
    from elsync.derive.codegen.selftest import KernelLib, back_to_back, check_symbols, shared_object

    folder, _ = arm2_lib
    lib = KernelLib(shared_object(folder, tmp_path / "k64.so", False), False)
    b2b = back_to_back(folder, lib)
    assert b2b["kernels"] == 7 and b2b["vectors"] >= 7 * 100
    subprocess.run(["make", "-s", "-C", str(folder), f"BUILD={tmp_path}"], check=True,
                   capture_output=True)
    syms = check_symbols(folder, tmp_path / "libplanar_arm2.a")["defined"]
    assert "planar_arm2_leader_step" in syms and "planar_arm2_ideal_leader" in syms
    assert not [s for s in syms if "follower" in s]


class _PivotError:
    """A float library whose mass_matrix pivots are off by a relative 1e-3 on the vectors where
    ``where(pivots)`` holds."""

    def __init__(self, flib, kernel: str, where) -> None:
        self.flib, self.kernel, self.where = flib, kernel, where
        self.hits = 0  # vectors altered

    def call(self, kernel, inputs, out_sizes):
        outs = self.flib.call(kernel, inputs, out_sizes)
        if kernel == self.kernel and self.where(outs[1]):
            outs[1] = (outs[1].astype(float) * (1 + 1e-3)).astype(np.float32)
            self.hits += 1
        return outs


def test_float_rule_of_the_pivots(arm2_lib, tmp_path: Path) -> None:
    """The LDL^T pivots of mass_matrix / plant are checked in float per vector against
    C_n kappa u where M is positive definite, and not where it is not (they are meaningless
    there by construction; the full-scale rule failed planar_arm3's leaders-only library on
    them). A 1e-3 error on the positive-definite vectors is caught by both rules; the same
    error on the others leaves the kappa rule unchanged and is caught by the bound rule (the
    float build runs the same algorithm there, so its own error bound holds)."""
    from conftest import casadi_kernels

    from elsync.derive.codegen.selftest import (
        KernelLib,
        back_to_back,
        float_failures,
        shared_object,
    )

    folder, _ = arm2_lib
    lib = KernelLib(shared_object(folder, tmp_path / "k64.so", False), False)
    flib = KernelLib(shared_object(folder, tmp_path / "k32.so", True), True)
    kern = "planar_arm2_kernel_mass_matrix"
    fns = casadi_kernels("planar_arm2")
    good = back_to_back(folder, lib, flib, fns)
    assert float_failures(good, 2) == [] and 0 < good["float_pivot_kappa"][kern] <= 16
    bad = back_to_back(folder, lib, _PivotError(flib, kern, lambda piv: bool(np.all(piv > 0))),
                       fns)
    assert any("mass_matrix: pivots" in f for f in float_failures(bad, 2))
    wrong_off = _PivotError(flib, kern, lambda piv: not np.all(piv > 0))
    off = back_to_back(folder, lib, wrong_off, fns)
    assert wrong_off.hits > 0  # the golden vectors do include non-positive-definite M
    assert off["float_pivot_kappa"] == good["float_pivot_kappa"]
    assert [f for f in float_failures(off, 2) if "error bound" in f or "its bound" in f]


def test_leaders_only_network_synchronizes(arm2_lib) -> None:
    folder, _ = arm2_lib
    ds = simulate("arm2_network", generated=folder)
    assert ds.sizes["agent"] == 4 and list(ds.role.values) == ["leader"] * 4
    # figures and arrays are labelled from the system module's LABELS / UNITS
    assert ds.attrs["q_labels"] == ["shoulder", "elbow"] and ds.q.attrs["units"] == ["rad"] * 2
    assert ds.attrs["estimates_bounded"] in (True, 1)
    assert "regressor_M2M1" in ds.attrs["unproved_checks"]
    t = ds.time.values
    err = ds.error_sync.values  # (time, agent)
    assert np.all(np.isfinite(err)) and np.all(np.isfinite(ds.q.values))
    window = float(ds.attrs["window_s"])
    late = t >= t[-1] - window
    early = (t > 0) & (t <= window)
    rms_late = np.sqrt(np.mean(err[late] ** 2, axis=0))
    rms_early = np.sqrt(np.mean(err[early] ** 2, axis=0))
    assert np.all(rms_late < rms_early / 10), (rms_early, rms_late)  # the errors decrease
    assert np.all(rms_late < SYNC_BOUND), rms_late
    tau_max = 20.0
    assert float(np.abs(ds.tau.values).max()) <= tau_max  # applied torques saturate
    # the error to the reference model (node 0) also ends small
    assert np.all(np.abs(ds.error_ref.values[-1]) < SYNC_BOUND)


def test_follower_edge_is_a_typed_error(arm2_lib, tmp_path: Path, capsys) -> None:
    folder, _ = arm2_lib
    with pytest.raises(E.LeadersOnlyError, match=r"edges\[2\] = \[1, 3\].*M2M1") as info:
        simulate("arm2_network", generated=folder, overrides={"edges": FOLLOWER_GRAPH})
    assert info.value.item == "edges[2] = [1, 3]" and info.value.regressors[0] == "M2M1"
    toml = tmp_path / "arm2_followers.toml"
    text = (ROOT / "scenarios" / "arm2_network.toml").read_text()
    toml.write_text(re.sub(r"(?m)^edges = .*$", f"edges = {FOLLOWER_GRAPH}", text))
    assert main(["simulate", str(toml), "--quiet", "--generated", str(folder), "--out",
                 str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "leaders-only" in err and "M2M1" in err and "[1, 3]" in err
    assert "Traceback" not in err and not (tmp_path / "o").exists()


def test_c_runtime_refuses_a_follower_on_a_leaders_only_library(arm2_lib) -> None:
    """Below the scenario check: els_create itself returns NULL for a follower."""
    folder, _ = arm2_lib
    info = load_system(folder)
    lib = native.load(info.name, info.folder)
    n, npar = info.n, len(info.params)
    params = np.tile([0.0833, 0.25, 1.0, 0.25, 0.0833], (3, 1))[:, :npar]
    gains = np.tile([50.0, 10.0, 10.0, 10.0, *[1.0] * n, *[20.0] * n, *[2.0] * n, 1.0, 0.01],
                    (3, 1))
    ref = np.zeros(1 + 4 * n)
    off = np.array([0, 2 * n, 4 * n + info.n_leader])  # tree order: node 0, agent 1, agent 2
    args = dict(n_agents=2, order=np.array([1, 2]), off=off, n_params=npar, params=params,
                n_gains=gains.shape[1], gains=gains, ref=ref, inject=1, integrator=0, rtol=1e-6,
                atol=1e-9, h0=1e-5, hmin=1e-12, hmax=1.0, max_steps=1000, structure=0)
    native.Network(lib, {**args, "pred": np.array([0, 0, 0])}).close()  # 2 leaders
    with pytest.raises(E.SimulationError, match="els_create"):
        native.Network(lib, {**args, "pred": np.array([0, 0, 1])})


def test_report_only_folder_names_the_override(arm2_report) -> None:
    folder, _ = arm2_report
    with pytest.raises(E.SystemNotFoundError, match=r"M2M1.*no finite linear-in-parameters"
                       r".*leaders-only library"):
        simulate("arm2_network", generated=folder)


def test_undecided_regressor_is_named_as_such(arm2_report, tmp_path: Path) -> None:
    """A regressor not formed within the budget (``decided: false``; derived for real under a
    tiny work budget in tests/test_cross_form.py) is not called non-existent, and no
    leaders-only library is offered for it."""
    folder, _ = arm2_report
    copy = tmp_path / "planar_arm2"
    shutil.copytree(folder, copy)
    der = json.loads((copy / "derivation.json").read_text())
    assert der["regressors"]["M2M1"]["decided"] is True
    for k in ("M2M1", "M2M1C1", "M2M1G1"):
        der["regressors"][k]["decided"] = False
    (copy / "derivation.json").write_text(json.dumps(der))
    with pytest.raises(E.SystemNotFoundError, match="not formed within the derivation's "
                       "expansion budget") as info:
        simulate("arm2_network", generated=copy)
    assert "leaders-only" not in str(info.value)


def test_layout_follower_null_needs_the_reason(arm2_lib, tmp_path: Path) -> None:
    folder, _ = arm2_lib
    copy = tmp_path / "planar_arm2"
    shutil.copytree(folder, copy)
    lay = json.loads((copy / "layout.json").read_text())
    del lay["follower_absent"]
    (copy / "layout.json").write_text(json.dumps(lay))
    with pytest.raises(E.SystemNotFoundError, match="layout.json: follower: null needs "
                       "follower_absent"):
        load_system(copy)
