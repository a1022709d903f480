"""Embedded gates (issue 5) on the committed generated/spacecraft, with the real tools:
arm-none-eabi-gcc, qemu-system-arm, cppcheck (MISRA addon), valgrind, gcc sanitizers.
A missing tool skips locally and fails when CI=true."""

from __future__ import annotations

import json
import os
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "embedded" / "tools"))
import embedded_gates as eg  # noqa: E402

SYSTEM = "spacecraft"


def _require(*tools):
    absent = [t for t in tools if shutil.which(t) is None]
    if absent:
        if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
            pytest.fail(f"CI=true and missing tools: {absent}")
        pytest.skip(f"missing tools: {absent}")


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    return tmp_path_factory.mktemp("embedded")


@pytest.fixture(scope="module")
def target_part(out):
    _require("arm-none-eabi-gcc", "arm-none-eabi-nm", "arm-none-eabi-size", "arm-none-eabi-objdump")
    return eg.target(SYSTEM, out)


@pytest.fixture(scope="module")
def pil_part(out):
    _require("arm-none-eabi-gcc", "qemu-system-arm", "gcc")
    return eg.pil(SYSTEM, out)


def test_target_build_sizes_stack_budgets(target_part):
    gates = target_part["gates"]
    assert all(gates.values()), gates
    for prec in ("double", "float"):
        e = target_part[prec]
        assert e["text_bytes"] > 0 and e["data_bytes"] == 0 and e["bss_bytes"] == 0
        assert set(e["stack"]) >= {f"{SYSTEM}_leader_step", f"{SYSTEM}_follower_step"}
        assert e["max_stack_bytes"] == max(e["stack"].values())
        # an entry point's worst case covers the kernel it calls
        assert e["stack"][f"{SYSTEM}_leader_step"] > \
            e["stack"][f"{SYSTEM}_kernel_leader_control_rates"]
    assert target_part["float"]["double_ops"] == []
    assert any(s.startswith("__aeabi_d") for s in target_part["double"]["undefined"])


def test_budget_regression_fails(target_part):
    e = target_part["double"]
    budget = {k: e[k] for k in ("text_bytes", "data_bytes", "bss_bytes", "max_stack_bytes")}
    budget["stack"] = dict(e["stack"])
    assert eg.budget_overruns(e, budget, 0.1) == []
    tight = {**budget, "text_bytes": int(e["text_bytes"] / 1.2)}
    assert any("text_bytes" in o for o in eg.budget_overruns(e, tight, 0.1))
    tight = {**budget, "stack": {**budget["stack"], f"{SYSTEM}_leader_step": 10}}
    assert any("leader_step" in o for o in eg.budget_overruns(e, tight, 0.1))


def test_stack_analysis_rejects_recursion():
    with pytest.raises(RuntimeError, match="cycle"):
        eg.worst_stack("a", {"a": 8, "b": 8}, {"a": {"b"}, "b": {"a"}})
    assert eg.worst_stack("a", {"a": 8, "b": 16, "c": 4}, {"a": {"b", "c"}}) == 24


def test_pil_hashes_equal_host_and_qemu(pil_part):
    for prec in ("double", "float"):
        e = pil_part[prec]
        assert e["host_hash"] == e["target_hash"], (prec, e)
        assert e["outputs"] > 10000
        assert e["qemu_seconds"] >= 0
    assert pil_part["gates"]["pil_host_golden_0ulp"]
    assert pil_part["gates"]["pil_target_golden_0ulp"]  # real newlib, no shim
    assert all(pil_part["gates"].values()), pil_part["gates"]


def test_analysis_gates(out):
    _require("gcc", "make", "cppcheck", "valgrind", "arm-none-eabi-gcc")
    part = eg.analysis(SYSTEM, out)
    assert part["skipped"] == []
    assert all(part["gates"].values()), {k: v for k, v in part["gates"].items() if not v}
    a = part["analysis"]
    assert all(a["flag_hygiene"]["refused"].values())
    assert a["flag_hygiene"]["fast_math_breaks_0ulp"]
    # the -ffast-math library was loaded in a child: this process still keeps float subnormals
    # (crtfastmath would have switched it to flush-to-zero for the rest of the session)
    assert np.float32(1e-40) != 0 and np.float64(1e-310) != 0


def test_misra_verdict_rules():
    base = {"10.3": 5, "15.5": 2}
    assert eg.misra_verdict({"10.3": 9}, base) == ([], [])
    assert eg.misra_verdict({"10.3": 1, "8.4": 1}, base) == (["8.4"], [])
    for rule in ("17.2", "21.3", "1.3"):
        assert eg.misra_verdict({rule: 1}, {**base, rule: 1})[1] == [rule]


def test_grep_gate_catches_forbidden(tmp_path):
    assert eg.grep_gate(eg.folder_of(SYSTEM), SYSTEM) == []
    folder = tmp_path / "x"
    shutil.copytree(eg.folder_of(SYSTEM), folder)
    c = folder / f"{SYSTEM}.c"
    c.write_text(c.read_text() + "\n#error nope\nstatic void f(void) { free(0); }\n")
    hits = eg.grep_gate(folder, SYSTEM)
    assert len(hits) == 2


def test_report_merge(tmp_path):
    eg.merge(tmp_path, {"system": SYSTEM, "double": {"host_hash": "a"}, "gates": {"g1": True}})
    r = eg.merge(tmp_path, {"system": SYSTEM, "float": {"host_hash": "b"}, "gates": {"g2": False}})
    assert r["double"]["host_hash"] == "a" and r["float"]["host_hash"] == "b"
    assert r["gates"] == {"g1": True, "g2": False}
    assert json.loads((tmp_path / "report.json").read_text()) == r
    assert "FAIL g2" in (tmp_path / "report.md").read_text()


def test_worst_case_stack_on_every_board(target_part):
    """Issue 22: a static worst-case stack per entry point on every board and precision whose
    tools are installed (the board file's flags), in budget; the M4F's figure computed this way
    equals the one of the M4F gate."""
    boards = target_part.get("boards", {})
    assert set(boards) | {s.removeprefix("stack_") for s in target_part.get("skipped", [])} \
        >= {"mps2_an386", "mps2_an500", "riscv32_virt"}
    for name, per in boards.items():
        for prec, e in per.items():
            assert target_part["gates"][f"stack_{name}_{prec}"], (name, prec, e)
            s = e["stack"]
            assert e["max_stack_bytes"] == max(s.values())
            for role in ("leader", "follower"):
                assert s[f"{SYSTEM}_{role}_step"] > s[f"{SYSTEM}_kernel_{role}_control_rates"]
                assert e["deepest"][f"{SYSTEM}_{role}_step"][0] == f"{SYSTEM}_{role}_step"
            if name == "mps2_an386":
                assert s == target_part[prec]["stack"]
            else:
                assert target_part["gates"][f"stack_budget_{name}_{prec}"], e["budget_exceeded"]
    assert {"mps2_an500"} <= set(boards) and set(boards["mps2_an500"]) == {"float", "double"}


def test_stack_per_board_refuses_recursion_and_function_pointers(tmp_path):
    import boards as B
    import stack_usage as su

    _require("arm-none-eabi-gcc", "arm-none-eabi-nm", "arm-none-eabi-objdump")
    board = B.load("mps2_an500")
    with pytest.raises(su.StackError, match="cycle"):
        su.worst_path("a", {"a": 8, "b": 8}, {"a": {"b"}, "b": {"a"}})
    assert su.worst_path("a", {"a": 8, "b": 16, "c": 4}, {"a": {"b", "c"}}) == (24, ["a", "b"])
    for extra, why in (
            ("typedef int (*fp_t)(int);\nint spacecraft_fp(fp_t f, int x);\n"
             "int spacecraft_fp(fp_t f, int x) { return f(x) + 1; }\n", "indirect call"),
            ("int spacecraft_rec(int n);\nint spacecraft_rec(int n) {\n"
             "  return n > 1 ? spacecraft_rec(n - 1) + spacecraft_rec(n - 2) : n;\n}\n",
             "cycle")):
        folder = tmp_path / why.replace(" ", "_") / SYSTEM
        shutil.copytree(eg.folder_of(SYSTEM), folder)
        c = folder / f"{SYSTEM}.c"
        c.write_text(c.read_text() + "\n" + extra)
        with pytest.raises(su.StackError, match=why):
            su.board_stack(board, folder, SYSTEM, "float", tmp_path / "b")
