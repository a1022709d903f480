"""spacecraft_full end to end (issue 10 items 4-5): derived into a temp folder through the
pipeline (every required check holds for the full structure with Lambda = lambda I, C library
compiled and self-tested), the Lambda form in layout.json and in the C gain check, the float rule
of the mass-matrix-inverting kernels (and that it catches wrong kernels), the scenario's typed
error for a non-scalar Lambda, a short simulated horizon, and the committed
generated/spacecraft_full reproduced byte for byte. Bounded: one derivation (about
10 s), one self-test (about 25 s), a 1 s horizon."""

from __future__ import annotations

import ctypes
import importlib
import json
from pathlib import Path

import numpy as np
import pytest
from conftest import casadi_kernels, kernel_libs

from elsync.derive import pipeline
from elsync.derive.codegen.selftest import KernelLib, back_to_back, float_failures
from elsync.runtime import errors as E
from elsync.runtime.metrics import metrics
from elsync.runtime.scenario import load
from elsync.runtime.simulate import simulate

selftest_module = importlib.import_module("derive.codegen.selftest")
NAME = "spacecraft_full"
P = ctypes.POINTER(ctypes.c_double)


def KERNELS() -> dict:  # noqa: N802 - the system's kernels by C name (cached derivation)
    return casadi_kernels(NAME)


@pytest.fixture(scope="module")
def folder(published) -> Path:
    out = published(NAME)  # the test run's shared tree (tests/conftest.py): read only
    assert out.failed == [] and out.library == "generated", out.failed
    assert out.selftest["max_ulp"] == 0
    assert out.selftest["float_kappa"] and all(
        v <= out.selftest["float_kappa_bound"] for v in out.selftest["float_kappa"].values())
    return out.folder


@pytest.fixture(scope="module")
def libs(folder: Path, tmp_path_factory) -> tuple[KernelLib, KernelLib]:
    return kernel_libs(folder, tmp_path_factory.mktemp("full_so"))


def test_report_and_layout_carry_the_scalar_lambda(folder: Path) -> None:
    der = json.loads((folder / "derivation.json").read_text())
    assert der["lambda_form"] == "scalar"
    assert der["structures"]["failed"]["full"] == []
    assert der["checks"]["theorem_2"]["holds"] is True
    lay = json.loads((folder / "layout.json").read_text())
    lam = next(g for g in lay["gains"] if g["name"] == "Lambda")
    assert {k: lam[k] for k in ("name", "size", "form")} == {"name": "Lambda", "size": 3,
                                                            "form": "scalar"}
    man = json.loads((folder / "manifest.json").read_text())
    assert man["failed_checks"] == [] and man["library"] == "generated"


def test_committed_tree_is_reproduced_byte_for_byte(folder: Path) -> None:
    from elsync.derive import treecheck

    committed = pipeline.ROOT / "generated" / NAME
    found = treecheck.compare(committed, folder)
    assert not found, treecheck.report(found, f"generated/{NAME}")


def test_c_gain_check_refuses_differing_lambda_entries(folder: Path, libs) -> None:
    lib = libs[0].lib  # wrapper + double kernels
    n = 3
    lim = np.r_[np.ones(n), 0.1 * np.ones(n), 1.0, 1e-3]
    mask = np.ones(sum(m["size"] for m in json.loads((folder / "layout.json").read_text())
                       ["leader"]["members"] if "mask" in m))
    lay = json.loads((folder / "layout.json").read_text())
    for lam, want in (([2.0, 2.0, 2.0], 0), ([1.0, 2.0, 1.0], 3), ([1.0, 1.0, 1.0 + 1e-12], 3)):
        g = np.r_[50.0, 10.0, 10.0, 10.0, lam]
        h = np.zeros(1)
        st = lib[f"{NAME}_leader_dt_max"](g.ctypes.data_as(P), lim.ctypes.data_as(P),
                                          ctypes.c_double(1.0), ctypes.c_double(1.0),
                                          h.ctypes.data_as(P))
        assert st == want, (lam, st)
        est = np.zeros(lay["leader"]["size"])
        before = est.copy()
        x, r, o = np.full(2 * n, 0.1), np.ones(n), np.full(5 * n + 1, 7.0)
        st = lib[f"{NAME}_leader_step"](x.ctypes.data_as(P), r.ctypes.data_as(P),
                                        g.ctypes.data_as(P), lim.ctypes.data_as(P),
                                        mask.ctypes.data_as(P), ctypes.c_double(1e-9),
                                        est.ctypes.data_as(P), o.ctypes.data_as(P))
        assert st == want, (lam, st)
        if want:  # E_GAIN: safe outputs, estimates bit-identical
            assert not o.any() and est.tobytes() == before.tobytes()


def test_float_rule_holds_and_is_tighter_than_full_scale(folder: Path, libs) -> None:
    lib, flib = libs
    b2b = back_to_back(folder, lib, flib, KERNELS())
    assert float_failures(b2b, 3) == []
    kern = f"{NAME}_kernel_ideal_leader"
    assert 0 < b2b["float_kappa"][kern] <= selftest_module.inverse_constant(3)
    assert 0 < max(b2b["float_bound"].values()) <= 1  # every kernel within its own bound
    # the shipped flight kernels are also small at full scale (a figure, no longer a rule)
    assert 0 < b2b["float_max_rel"] <= 1e-5


class _Wrong:
    """A float library whose ``kernel`` outputs are altered by ``alter(outputs, inputs)``."""

    def __init__(self, flib: KernelLib, kernel: str, alter) -> None:
        self.flib, self.kernel, self.alter = flib, kernel, alter

    def call(self, kernel, inputs, out_sizes):
        outs = self.flib.call(kernel, inputs, out_sizes)
        return self.alter(outs, inputs) if kernel == self.kernel else outs


def test_float_rule_catches_wrong_kernels(folder: Path, libs) -> None:
    """A sign error in one K_tau* entry, a 1e-4 relative error everywhere, and a 2e-5 relative
    error only where M is well conditioned (|K_tau*| small): the last one is invisible at full
    scale (the ill-conditioned vectors set the scale) and caught per vector."""
    lib, flib = libs
    kern = f"{NAME}_kernel_ideal_leader"

    def sign(outs, _ins):
        outs[-2] = outs[-2].copy()  # outputs: Theta_M, Theta_C, K_tau, piv
        outs[-2][4] = -outs[-2][4]
        return outs

    def relative(outs, _ins):
        outs[-2] = (outs[-2] * np.float32(1 + 1e-4)).astype(np.float32)
        return outs

    def well_conditioned_only(outs, ins):
        M = lib.call(f"{NAME}_kernel_mass_matrix", [ins[0], ins[1]], [9, 3])[0]
        if np.linalg.cond(M.reshape(3, 3, order="F")) < 5:
            outs[-2] = (outs[-2].astype(float) * (1 + 2e-5)).astype(np.float32)
        return outs

    for alter in (sign, relative, well_conditioned_only):
        b2b = back_to_back(folder, lib, _Wrong(flib, kern, alter), KERNELS())
        bad = float_failures(b2b, 3)
        assert bad and all(kern in b for b in bad), (alter.__name__, bad)
        assert b2b["float_bound"][kern] > 1, alter.__name__  # the bound rule sees each of them
    # At full scale the last bug is invisible: the figure moves by under 1 %.
    base = back_to_back(folder, lib, flib, KERNELS())["float_rel"][kern]
    wrong = back_to_back(folder, lib, _Wrong(flib, kern, well_conditioned_only),
                         KERNELS())["float_rel"][kern]
    assert abs(wrong - base) <= 0.01 * base


def test_scenario_refuses_a_non_scalar_lambda(folder: Path) -> None:
    with pytest.raises(E.GainFormError, match=r"gains\.Lambda.*entry 1.*lambda I") as info:
        load(NAME, {"gains": {"Lambda": [1.0, 2.0, 1.0]}}, generated=folder)
    assert info.value.item == "gains.Lambda"
    assert load(NAME, {"gains": {"Lambda": [2.0, 2.0, 2.0]}}, generated=folder).Lambda.tolist() \
        == [2.0, 2.0, 2.0]


def test_network_runs_a_short_horizon(folder: Path) -> None:
    sc = load(NAME, {"output": {"t_final": 1.0}, "metrics": {"window": 0.5}}, generated=folder)
    assert sc.structure == "full" and sc.system.lambda_form == "scalar"
    res = simulate(sc)
    m = metrics(res)
    assert m["system"] == NAME and m["structure"] == "full"
    assert set(m["agents"]) == {"1", "2", "3", "4", "5", "6"}
    for k, (aid, a) in enumerate(m["agents"].items()):
        assert np.all(np.isfinite(res.estimates(k))), aid
        assert np.isfinite(a["final_error"]) and a["max_abs_tau"] <= 1.0 + 1e-12, aid
