"""The bad-input matrix under the cost probe on a board (issue 22): the worst-case path.

    python embedded/tools/bad_input_probe.py [--board NAME] [--precision float|double]
                                             [--system S] [--out out/target]

Cross-builds ``tests/c/harness_bad_inputs.c`` (NaN/Inf in every input, bad gains, limits and dt,
bad masks and their precedence, subnormals, extreme finite inputs, NULL pointers, the plant's
and dt_max's bad inputs: the analysis gate's matrix) with the generated library for the board,
every call of a public entry point going through ``embedded/flight/probe_bad_inputs.c``
(``--wrap``), and runs it on QEMU under ``-icount`` (the board's ``icount_shift``). Guest
instructions per call, per entry point and per bad-input class (and per returned status): calls,
min, mean, max; the class ``nominal`` is the harness's accepted reference call (the typical
path). The harness's own checks must pass on the board too. The worst case per entry point is
gated by ``bad_inputs`` in ``embedded/flight_budgets.json`` (margin as there); figures merge
into OUT/report.json under ``bad_inputs.<board>.<precision>``. Exit 1 when a check or a budget
fails; a missing tool skips (exit 0) unless CI=true and the board is required.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import boards as B  # noqa: E402

from elsync.derive import precision as P  # noqa: E402
from elsync.derive.codegen import toolchain  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
EMB = ROOT / "embedded"
HARNESS = ROOT / "tests" / "c" / "harness_bad_inputs.c"
WRAPPER = EMB / "flight" / "probe_bad_inputs.c"
BUDGETS = EMB / "flight_budgets.json"
ENTRIES = ("leader_step", "follower_step", "leader_control", "follower_control", "leader_rates",
           "follower_rates", "leader_control_rates", "follower_control_rates", "plant",
           "mass_matrix", "ideal_leader", "ideal_follower", "leader_dt_max", "follower_dt_max")


class ProbeError(Exception):
    """The board's run printed no usable figures."""


def _run(cmd: list, timeout: float = 600) -> subprocess.CompletedProcess:
    proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True,
                          timeout=timeout, check=False)
    if proc.returncode != 0:
        raise RuntimeError(" ".join(map(str, cmd)) + "\n" + proc.stderr[-3000:])
    return proc


def build(board: B.Board, folder: Path, system: str, precision: str, out: Path) -> Path:
    """The harness + library + probe image for ``board`` in ``precision``."""
    out.mkdir(parents=True, exist_ok=True)
    pf = P.defines(system, precision)
    lib_flags = [*board.cflags, *toolchain.OPT, *toolchain.STRICT, "-ffunction-sections",
                 "-fdata-sections", *pf]
    sysdef = [f"-DSYS={system}", f"-DSYSU={system.upper()}", "-I", folder, "-I", EMB]
    objs = []
    for src, flags in (
            (folder / f"{system}.c", lib_flags),
            (folder / P.kernels_file(system, precision), [*lib_flags, "-Wno-unused-parameter"]),
            (HARNESS, [*board.cflags, *toolchain.strict("c99"), "-O2", *pf, *sysdef,
                       "-DHARNESS_PROBE", "-Dmain=harness_main", "-Dprintf=harness_printf"]),
            (WRAPPER, [*board.cflags, *toolchain.strict("c99"), "-O2", *pf, *sysdef]),
            (board.probe, [*board.cflags, "-O2"]),
            (board.semihost, [*board.cflags, "-O2", "-I", EMB])):
        obj = out / f"{src.stem}.o"
        _run([board.cc, *flags, "-c", src, "-o", obj])
        objs.append(obj)
    elf = out / f"bad_inputs_{system}_{board.name}_{precision}.elf"
    wraps = [f"-Wl,--wrap={system}_{e}" for e in ENTRIES]
    _run([board.cc, *board.cflags, *board.ldflags, "-T", board.linker_script, "-Wl,--gc-sections",
          *wraps, board.startup, *objs, "-lm", "-o", elf])
    return elf


def run_board(board: B.Board, elf: Path, timeout: float = 1200) -> tuple[int, str, float]:
    cmd = [*board.qemu, "-display", "none", "-monitor", "none", "-serial", "none",
           "-semihosting-config", "enable=on,target=native", "-icount",
           f"shift={board.icount_shift}", "-kernel", elf]
    t0 = time.perf_counter()
    proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True,
                          timeout=timeout, check=False)
    return proc.returncode, proc.stdout + proc.stderr, time.perf_counter() - t0


def parse(log: str) -> dict:
    """{ticks_per_instruction, checks, failures, entries: {entry: {classes, statuses, typical,
    worst, worst_class}}} from the board's log; instructions = (ticks - probe overhead) /
    ticks per instruction of the calibration loop (two instructions per iteration)."""
    calib = re.search(r"^probe calib 10000 (\d+) 20000 (\d+) overhead (\d+)", log, re.M)
    summary = re.search(r"^(\d+) checks, (\d+) failures", log, re.M)
    if calib is None or summary is None:
        raise ProbeError(f"no calibration or summary line in the board's log:\n{log[-1500:]}")
    c1, c2, over = (int(x) for x in calib.groups())
    per = (c2 - c1) / 20000.0
    if not per > 0:
        raise ProbeError(f"calibration gave {c1}, {c2} ticks: is -icount on?")

    def instr(ticks: float) -> int:
        return int(round((ticks - over) / per))

    entries: dict = {}
    for m in re.finditer(r"^(bad|badst) (\w+) (\w+) calls (\d+) min (\d+) max (\d+) sum (\d+) "
                         r"(\d+)$", log, re.M):
        kind, entry, what, calls = m.group(1), m.group(2), m.group(3), int(m.group(4))
        total = (int(m.group(7)) << 32) + int(m.group(8))
        row = {"calls": calls, "min": instr(int(m.group(5))), "max": instr(int(m.group(6))),
               "mean": instr(total / calls)}
        e = entries.setdefault(entry, {"classes": {}, "statuses": {}})
        e["classes" if kind == "bad" else "statuses"][what] = row
    for e in entries.values():
        cls = e["classes"]
        worst = max(cls, key=lambda k: cls[k]["max"])
        e["worst"], e["worst_class"] = cls[worst]["max"], worst
        e["calls"] = sum(c["calls"] for c in cls.values())
        nominal = cls.get("nominal")
        e["typical"] = nominal["max"] if nominal else None   # the accepted reference call
        ok = e["statuses"].get("0")
        e["accepted_max"] = ok["max"] if ok else None
        refused = [v["max"] for k, v in e["statuses"].items() if k != "0"]
        e["refused_max"] = max(refused) if refused else None
    return {"ticks_per_instruction": per, "checks": int(summary.group(1)),
            "failures": int(summary.group(2)), "entries": entries}


def budget_overruns(result: dict, budget: dict | None, margin: float) -> list[str]:
    """Entry points whose worst case exceeds its budget by more than ``margin``."""
    if not budget:
        return ["no bad_inputs budget recorded"]
    over = []
    for entry, e in sorted(result["entries"].items()):
        b = budget.get(entry)
        if b is None:
            over.append(f"{entry}: no budget")
        elif e["worst"] > b * (1 + margin):
            over.append(f"{entry} worst {e['worst']} ({e['worst_class']}) > {b} + {margin:.0%}")
    return over


def budget_of(board: str, system: str, precision: str) -> tuple[dict | None, float]:
    data = json.loads(BUDGETS.read_text())
    b = data.get(board, {}).get(system, {}).get(precision, {}).get("bad_inputs")
    return b, float(data.get("margin", 0.1))


def measure(board: B.Board, system: str, precision: str, work: Path) -> dict:
    """Build, run and parse; adds the budget verdict (``budget_exceeded``)."""
    folder = ROOT / "generated" / system
    elf = build(board, folder, system, precision, work)
    status, log, seconds = run_board(board, elf)
    res = parse(log)
    res.update({"board": board.name, "precision": precision, "exit_status": status,
                "qemu_seconds": round(seconds, 2), "icount_shift": board.icount_shift})
    budget, margin = budget_of(board.name, system, precision)
    res["budget_exceeded"] = budget_overruns(res, budget, margin)
    return res


def table(res: dict) -> str:
    lines = [f"{res['board']} {res['precision']}: {res['checks']} checks, {res['failures']} "
             f"failures on the board ({res['qemu_seconds']} s)",
             f"{'entry':<24} {'calls':>6} {'typical':>8} {'worst':>8}  worst class"]
    for name, e in res["entries"].items():
        lines.append(f"{name:<24} {e['calls']:>6} {e['typical'] or '-':>8} {e['worst']:>8}  "
                     f"{e['worst_class']}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--board", default=B.DEFAULT)
    ap.add_argument("--precision", choices=B.PRECISIONS, default=None)
    ap.add_argument("--system", default="spacecraft")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "target")
    a = ap.parse_args(argv)
    try:
        board = B.load(a.board)
    except B.BoardError as exc:
        print(f"bad_input_probe: {exc}", file=sys.stderr)
        return 2
    prec = a.precision or board.hardware_precisions[0]
    if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", a.system) or prec not in board.precisions:
        print(f"bad_input_probe: bad system {a.system!r} or precision {prec!r}", file=sys.stderr)
        return 2
    missing = [t for t in board.tools if shutil.which(t) is None]
    if missing:
        ci = os.environ.get("CI", "").lower() in ("1", "true", "yes")
        print(f"bad_input_probe: SKIP {board.name}: {', '.join(missing)} not installed "
              f"(packages: {' '.join(board.packages)})", file=sys.stderr)
        return 1 if ci and board.ci == "required" else 0
    with tempfile.TemporaryDirectory(prefix="elsync-bad-") as tmp:
        res = measure(board, a.system, prec, Path(tmp))
    import embedded_gates

    embedded_gates.merge_section(a.out, a.system, "bad_inputs", board.name, prec, res)
    print(table(res))
    for o in res["budget_exceeded"]:
        print(f"  OVER BUDGET {o}")
    print(f"report: {a.out / 'report.json'} (bad_inputs.{board.name}.{prec})")
    ok = res["exit_status"] == 0 and res["failures"] == 0 and not res["budget_exceeded"]
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
