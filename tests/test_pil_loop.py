"""The closed loop on the target (issue 22): every board's controllers on QEMU, in lockstep with
the host's plants, give the SIL digest bit for bit, in float and in double, with -icount on and
off; the cost of a step is counted on the board and gated by embedded/flight_budgets.json.
A required board's missing tool skips locally and fails when CI=true; an opt-in board (its file
says why) skips when its tools are absent."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "embedded" / "tools"))
import boards as B  # noqa: E402
import pil_loop  # noqa: E402

from elsync.runtime import flight  # noqa: E402
from elsync.runtime.scenario import load  # noqa: E402

BUDGETS = json.loads((ROOT / "embedded" / "flight_budgets.json").read_text())
CASES = [(b, p) for b in B.names() for p in B.load(b).precisions]


def _require(board: B.Board) -> None:
    absent = [t for t in board.tools if shutil.which(t) is None]
    if absent:
        if board.ci == "required" and os.environ.get("CI", "").lower() in ("1", "true", "yes"):
            pytest.fail(f"CI=true and board {board.name} misses {absent}")
        pytest.skip(f"board {board.name}: missing {absent} ({board.opt_in_reason or 'local'})")


def _sc(t_final: float = 0.02, rate: float = 10000.0):
    return load("paper_mu1", {"output": {"t_final": t_final, "dt": 0.001},
                              "flight": {"rate_hz": rate}})


def _pil(sc, board: B.Board, prec: str, tmp: Path, guard: bool = True, probe: bool = False,
         icount: int | None = None) -> tuple[flight.FlightRun, pil_loop.OnBoard]:
    elf = pil_loop.target_elf(sc, board, prec, tmp, probe=probe)
    ctl = pil_loop.OnBoard(board, elf, prec, icount)
    try:
        run = flight.simulate_flight(sc, ctl, guard=guard)
    finally:
        ctl.close()
    assert ctl.exit_status == 0, ctl.log
    return run, ctl


def test_every_board_file_is_valid() -> None:
    assert {"mps2_an386", "mps2_an500", "riscv32_virt"} <= set(B.names())
    for name in B.names():
        b = B.load(name)
        assert b.hardware_precisions and set(b.hardware_precisions) <= set(b.precisions)
        assert b.ci == "required" or b.opt_in_reason
    assert B.load("mps2_an500").ci == "required"
    assert "double" in B.load("mps2_an500").hardware_precisions


def test_a_bad_board_file_names_its_key(tmp_path: Path, monkeypatch) -> None:
    good = (B.BOARDS / "mps2_an386.toml").read_text()
    monkeypatch.setattr(B, "BOARDS", tmp_path)
    for text, item in ((good.replace('ci = "required"', 'ci = "sometimes"'), "ci"),
                       (good.replace('"float", "double"]', '"half"]'), "precisions"),
                       (good + "\nrun = 'rm -rf /'\n", "run"),
                       (good.replace('linker_script = "mps2_an386.ld"',
                                     'linker_script = "../../etc/passwd"'), "linker_script")):
        (tmp_path / "x.toml").write_text(text)
        with pytest.raises(B.BoardError) as exc:
            B.load("x")
        assert exc.value.item == item
    with pytest.raises(B.BoardError, match="no such board"):
        B.load("nope")


@pytest.mark.parametrize("board_name, prec", CASES)
def test_pil_digest_equals_sil(board_name: str, prec: str, tmp_path: Path) -> None:
    board = B.load(board_name)
    _require(board)
    sc = _sc(0.005 if (prec == "double" and "double" not in board.hardware_precisions)
             else 0.02)
    sil = flight.simulate_flight(sc, flight.InProcess(sc.system, prec), guard=False)
    pil, _ = _pil(sc, board, prec, tmp_path, guard=False)
    assert pil.digest == sil.digest and pil.periods == sil.periods


def test_icount_and_the_probe_change_no_bit_and_steps_stay_in_budget(tmp_path: Path) -> None:
    for name in B.names():
        board = B.load(name)
        if any(shutil.which(t) is None for t in board.tools):
            continue
        for prec in board.hardware_precisions:
            sc = _sc(0.01)
            sil = flight.simulate_flight(sc, flight.InProcess(sc.system, prec))
            plain, _ = _pil(sc, board, prec, tmp_path / f"{name}-{prec}-a", icount=0)
            probed, ctl = _pil(sc, board, prec, tmp_path / f"{name}-{prec}-b", probe=True,
                               icount=board.icount_shift)
            assert sil.digest == plain.digest == probed.digest, (name, prec)
            costs = pil_loop.probe_costs(ctl.log)
            budget = BUDGETS[name]["spacecraft"][prec]
            for c in costs["agents"].values():
                assert c["calls"] == sil.periods and 0 < c["min"] <= c["mean"] <= c["max"]
                limit = budget[f"{c['role']}_step"] * (1 + BUDGETS["margin"])
                assert c["max"] <= limit, (name, prec, c, limit)


def test_make_pil_runs_the_closed_loop_and_reports(tmp_path: Path) -> None:
    _require(B.load(B.DEFAULT))
    out = tmp_path / "flight"
    proc = subprocess.run([sys.executable, str(ROOT / "embedded" / "tools" / "pil_loop.py"),
                           "pil", "paper_mu1", "--t-final", "0.01", "--rate", "10000",
                           "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "EQUAL" in proc.stdout
    report = json.loads(next(out.glob("*.json")).read_text())
    assert report["digest_equal"] and report["pil"]["digest"] == report["sil"]["digest"]
    for args in (["pil", "no_such_scenario"], ["pil", "paper_mu1", "--board", "x;touch y"],
                 ["pil", "paper_mu1", "--precision", "half"]):
        proc = subprocess.run([sys.executable, str(ROOT / "embedded" / "tools" / "pil_loop.py"),
                               *args, "--out", str(out)], capture_output=True, text=True)
        assert proc.returncode == 2 and "Traceback" not in proc.stderr, (args, proc.stderr)


def test_the_executive_on_the_board_keeps_its_rate(tmp_path: Path) -> None:
    """The bare-metal executive on the M4F, paced by SysTick under -icount (8 ns per guest
    instruction): PIL digest = SIL digest, 0 overruns at the scenario's 1 kHz, and overruns
    counted when six agents cannot fit in a 10 us period."""
    board = B.load(B.DEFAULT)
    _require(board)
    for rate, t_final, overruns in ((1000.0, 0.05, 0), (100000.0, 0.001, None)):
        sc = _sc(t_final, rate)
        sil = flight.simulate_flight(sc, flight.InProcess(sc.system, "float", executive=True))
        elf = pil_loop.target_elf(sc, board, "float", tmp_path / str(rate), executive=True)
        ctl = pil_loop.OnBoard(board, elf, "float", board.timing_shift, sleep_off=True)
        try:
            pil = flight.simulate_flight(sc, ctl)
        finally:
            ctl.close()
        assert pil.digest == sil.digest and ctl.exit_status == 0
        timer = pil_loop.timer_report(ctl.log)
        assert timer["ticks"] >= sil.periods
        if overruns is None:
            assert timer["overruns"] > 0, timer
        else:
            assert timer["overruns"] == overruns, timer


def test_kernel_cycle_estimates_on_the_m4_model() -> None:
    """llvm-mca's Cortex-M4 model on the float kernels: every kernel gets an estimate, the
    fused control kernels at 1-2 cycles per instruction."""
    import mca

    board = B.load("mps2_an386")
    if shutil.which("llvm-mca") is None or shutil.which(board.cc) is None:
        if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
            pytest.fail("CI=true and llvm-mca or the cross compiler is missing")
        pytest.skip("llvm-mca or arm-none-eabi-gcc not installed")
    kc = mca.kernel_cycles(board, ROOT / "generated" / "spacecraft", "spacecraft", "float")
    for role in ("leader", "follower"):
        k = kc[f"spacecraft_kernel_{role}_control_rates"]
        assert 1.0 <= k["cycles"] / k["instructions"] <= 2.0, k
    assert mca.kernel_cycles(board, ROOT / "generated" / "spacecraft", "spacecraft",
                             "double") == {}  # soft-float: calls into libgcc, no estimate


@pytest.mark.parametrize("board_name", ["mps2_an500", "riscv32_virt"])
def test_kernel_cycle_estimates_on_the_m7_and_rv32_models(board_name: str) -> None:
    """Issue 22: the M7 (LLVM 14's model with vcmpe -> vcmp and it -> nop in the text it reads)
    and the RV32 (SiFive 7 series, +m,+a,+f,+d,+c) get estimates in both precisions; the
    rewrites keep gcc's instruction count."""
    import mca

    board = B.load(board_name)
    if shutil.which("llvm-mca") is None or shutil.which(board.cc) is None:
        if board.ci == "required" and os.environ.get("CI", "").lower() in ("1", "true", "yes"):
            pytest.fail("CI=true and llvm-mca or the cross compiler is missing")
        pytest.skip(f"llvm-mca or {board.cc} not installed")
    assert board.mca_cpu
    for prec in ("float", "double"):
        kc = mca.kernel_cycles(board, ROOT / "generated" / "spacecraft", "spacecraft", prec)
        for role in ("leader", "follower"):
            k = kc[f"spacecraft_kernel_{role}_control_rates"]
            assert 1.0 <= k["cycles"] / k["instructions"] <= 4.0, (prec, k)
            if board_name == "mps2_an500":
                assert k["rewrites"]["vcmpe->vcmp"] > 0
        est = mca.step_cycles(kc, "spacecraft", {"leader_step": 1000, "follower_step": 1000})
        assert set(est) == {"leader_step", "follower_step"}
    lines = ["\tite\thi", "\tvmovhi.f64\td4, d2", "\tvmovls.f64\td3, d0", "\tvcmpe.f32\ts0, s1"]
    out, counts = mca.rewrite_m7(lines)
    assert out == ["\tnop", "\tvmov.f64\td4, d2", "\tvmov.f64\td3, d0", "\tvcmp.f32\ts0, s1"]
    assert counts == {"vcmpe->vcmp": 1, "it->nop": 1}


BAD_CASES = [(b, p) for b in B.names() for p in B.load(b).precisions]


@pytest.mark.parametrize("board_name, prec", BAD_CASES)
def test_bad_input_matrix_under_the_probe_in_budget(board_name: str, prec: str,
                                                    tmp_path: Path) -> None:
    """Issue 22, the worst-case path: the bad-input harness on the board under the probe passes
    its checks there too; per entry point the worst count over the matrix is at least the
    typical (accepted, nominal) one and within its budget (bad_inputs, margin)."""
    import bad_input_probe as bip

    board = B.load(board_name)
    _require(board)
    res = bip.measure(board, "spacecraft", prec, tmp_path)
    assert res["exit_status"] == 0 and res["failures"] == 0 and res["checks"] > 100000, res
    e = res["entries"]
    assert {"leader_step", "follower_step", "leader_control", "follower_control_rates",
            "plant", "leader_dt_max"} <= set(e)
    for role in ("leader", "follower"):
        s = e[f"{role}_step"]
        assert s["typical"] and s["worst"] >= s["typical"] >= s["classes"]["nominal"]["min"] > 0
        assert s["refused_max"] is not None and s["accepted_max"] is not None
        assert {"nonfinite", "gain", "limit", "dt", "mask", "extreme", "null"} <= set(s["classes"])
        # the harness's nominal call costs what the closed loop's accepted steps cost (10 %)
        closed = BUDGETS[board_name]["spacecraft"][prec][f"{role}_step"]
        assert abs(s["typical"] - closed) <= 0.1 * closed, (role, s["typical"], closed)
    assert res["budget_exceeded"] == [], res["budget_exceeded"]
    budget, margin = bip.budget_of(board_name, "spacecraft", prec)
    assert budget is not None
    tight = {**budget, "leader_step": int(e["leader_step"]["worst"] / 1.2)}
    assert any("leader_step" in o for o in bip.budget_overruns(res, tight, margin))
