"""Embedded gates of a generated elsync library (issue 5): target build, PIL, analysis.

    python embedded/tools/embedded_gates.py target   [--system S] [--out out/target]
    python embedded/tools/embedded_gates.py pil      [--system S] [--out out/target]
    python embedded/tools/embedded_gates.py analysis [--system S] [--out out/target]

Each command merges its figures and gates into OUT/report.json and rewrites OUT/report.md; exit
status 1 when a gate fails. A missing tool skips its gates with a message, except when CI=true,
where it is a failure.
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

ROOT = Path(__file__).resolve().parents[2]
EMB = ROOT / "embedded"
sys.path.insert(0, str(Path(__file__).resolve().parent))
import boards as B  # noqa: E402
import pil_table  # noqa: E402
import stack_usage  # noqa: E402

from elsync.derive import precision as P  # noqa: E402
from elsync.derive.codegen import toolchain  # noqa: E402

ARM = "arm-none-eabi-"
CPU = ["-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16"]
TARGET_FLAGS = [*CPU, *toolchain.OPT, *toolchain.STRICT, "-ffunction-sections",
                "-fdata-sections"]
HOST_FLAGS = [*toolchain.OPT, *toolchain.STRICT]
QEMU = ["qemu-system-arm", "-M", "mps2-an386", "-cpu", "cortex-m4", "-display", "none",
        "-monitor", "none", "-serial", "none", "-semihosting-config", "enable=on,target=native"]
LIBM = toolchain.LIBM_DOUBLE
FORBIDDEN_MISRA = ("17.2", "21.3", "1.3")
GREP = re.compile(r"\b(malloc|calloc|realloc|free|alloca|printf)\s*\(|^\s*#\s*error\b", re.M)
PRECISIONS = ("double", "float")


class Missing(Exception):
    """A tool is not installed."""


def in_ci() -> bool:
    return os.environ.get("CI", "").lower() in ("1", "true", "yes")


def need(*tools: str) -> None:
    absent = [t for t in tools if shutil.which(t) is None]
    if absent:
        raise Missing(", ".join(absent))


def run(cmd: list[str], cwd: Path | None = None, check: bool = True, timeout: float = 600,
        env: dict | None = None) -> subprocess.CompletedProcess:
    proc = subprocess.run([str(c) for c in cmd], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, env=env)
    if check and proc.returncode != 0:
        raise RuntimeError(f"{' '.join(map(str, cmd))}\n{proc.stdout[-3000:]}{proc.stderr[-3000:]}")
    return proc


def folder_of(system: str) -> Path:
    return ROOT / "generated" / system


def kernel_source(folder: Path, system: str, precision: str) -> Path:
    return folder / P.kernels_file(system, precision)


def pflags(system: str, precision: str) -> list[str]:
    return P.defines(system, precision)


# ------------------------------------------------------------------------------------- target

def build_library(folder: Path, system: str, precision: str, build: Path) -> list[Path]:
    """Cross-compile wrapper + kernels with stack usage and call-graph info; the objects."""
    build.mkdir(parents=True, exist_ok=True)
    objs = []
    for src in (folder / f"{system}.c", kernel_source(folder, system, precision)):
        obj = build / (src.stem + ".o")
        extra = ["-Wno-unused-parameter"] if "_kernels" in src.name else []
        run([ARM + "gcc", *TARGET_FLAGS, *extra, *pflags(system, precision), "-fstack-usage",
             "-fcallgraph-info=su", "-I", folder, "-c", src, "-o", obj], cwd=build)
        objs.append(obj)
    return objs


def exported(objs: list[Path]) -> list[str]:
    out = run([ARM + "nm", "-g", "--defined-only", *objs]).stdout
    return sorted({ln.split()[2] for ln in out.splitlines()
                   if len(ln.split()) == 3 and ln.split()[1] == "T"})


def sizes(objs: list[Path]) -> dict:
    out = run([ARM + "size", "-t", *objs]).stdout.splitlines()[-1].split()
    return {"text_bytes": int(out[0]), "data_bytes": int(out[1]), "bss_bytes": int(out[2])}


def undefined(objs: list[Path]) -> list[str]:
    out = run([ARM + "nm", "-u", *objs]).stdout
    return sorted({ln.split()[-1] for ln in out.splitlines() if ln.strip() and ":" not in ln})


def double_ops(undef: list[str]) -> list[str]:
    """Soft-float double helpers and double-precision libm among the undefined symbols."""
    return [s for s in undef if s.startswith(("__aeabi_d", "__adddf", "__muldf", "__divdf",
                                              "__subdf", "__extendsfdf", "__truncdfsf"))
            or s in LIBM]


def worst_stack(entry: str, frames: dict[str, int], calls: dict[str, set[str]]) -> int:
    """Own frame + deepest callee chain (:func:`stack_usage.worst_path`); a cycle (recursion)
    raises."""
    return stack_usage.worst_path(entry, frames, calls)[0]


def budget_overruns(entry: dict, b: dict | None, margin: float) -> list[str]:
    """Figures above their recorded budget by more than ``margin`` (a fraction)."""
    if b is None:
        return ["no budget recorded"]
    over = []
    for key in ("text_bytes", "data_bytes", "bss_bytes", "max_stack_bytes"):
        if entry[key] > b[key] * (1 + margin):
            over.append(f"{key} {entry[key]} > {b[key]} + {margin:.0%}")
    for e, v in entry["stack"].items():
        if v > b.get("stack", {}).get(e, 0) * (1 + margin):
            over.append(f"stack {e} {v} > {b.get('stack', {}).get(e)} + {margin:.0%}")
    return over


def misra_verdict(counts: dict[str, int], base: dict[str, int]) -> tuple[list[str], list[str]]:
    """(rules absent from the baseline, always-forbidden rules present)."""
    return sorted(set(counts) - set(base)), sorted(r for r in counts if r in FORBIDDEN_MISRA)


def target(system: str, out: Path) -> dict:
    need(ARM + "gcc", ARM + "nm", ARM + "size", ARM + "objdump")
    folder = folder_of(system)
    res: dict = {"system": system, "gates": {}}
    budgets = json.loads((EMB / "budgets.json").read_text())
    margin = float(budgets.get("margin", 0.1))
    m4f = B.load(B.DEFAULT)  # the board of these budgets; its disassembly rules: stack_usage
    for prec in PRECISIONS:
        build = out / "build" / prec
        shutil.rmtree(build, ignore_errors=True)
        objs = build_library(folder, system, prec, build)
        entries = exported(objs)
        su = stack_usage.su_frames(build)
        elf = stack_usage.link_image(m4f, objs, entries, build / "stack.elf")
        frames, calls, dynamic, _ = stack_usage.objdump_graph(m4f, elf)
        for name, (size, _kind) in su.items():     # gcc's own figure where it is larger
            if name in frames:
                frames[name] = max(frames[name], size)
        unbounded = sorted(n for n, (_, kind) in su.items() if kind != "static")
        stack = {e: worst_stack(e, frames, calls) for e in entries}
        undef = sorted(set(undefined(objs)) - set(entries))
        entry = {**sizes(objs), "max_stack_bytes": max(stack.values()), "stack": stack,
                 "undefined": undef, "dynamic_stack": sorted(set(unbounded) | (dynamic & set(su)))}
        res[prec] = entry
        res["gates"][f"target_build_{prec}"] = True
        res["gates"][f"stack_static_{prec}"] = not entry["dynamic_stack"]
        if prec == "float":
            entry["double_ops"] = double_ops(undef)
            res["gates"]["float_no_double"] = not entry["double_ops"]
        over = budget_overruns(entry, budgets.get(system, {}).get(prec), margin)
        entry["budget_exceeded"] = over
        res["gates"][f"budget_{prec}"] = not over
    board_stacks(system, out, res, budgets, margin)
    return res


def stack_overruns(entry: dict, b: dict | None, margin: float) -> list[str]:
    """A board's worst-case stack figures above their budget by more than ``margin``."""
    if b is None:
        return ["no budget recorded"]
    over = []
    if entry["max_stack_bytes"] > b["max_stack_bytes"] * (1 + margin):
        over.append(f"max_stack_bytes {entry['max_stack_bytes']} > {b['max_stack_bytes']} + "
                    f"{margin:.0%}")
    for e, v in entry["stack"].items():
        if v > b.get("stack", {}).get(e, 0) * (1 + margin):
            over.append(f"stack {e} {v} > {b.get('stack', {}).get(e)} + {margin:.0%}")
    return over


def board_stacks(system: str, out: Path, res: dict, budgets: dict, margin: float) -> None:
    """Worst-case stack per entry point on every board and precision (stack_usage.py, the
    board file's flags) into ``res["boards"][board][precision]``; gates ``stack_<board>_<p>``
    (static frames, no recursion, no function pointer) and ``stack_budget_<board>_<p>``
    (``boards`` in budgets.json). The M4F figure computed this way must equal the one above
    (``stack_m4f_methods_agree``). A board whose tools are missing skips, except in CI for a
    required board."""
    folder = folder_of(system)
    skipped = res.setdefault("skipped", [])
    for name in B.names():
        board = B.load(name)
        tools = [board.cc, *(board.tool_prefix + t for t in ("nm", "objdump"))]
        absent = [t for t in tools if shutil.which(t) is None]
        if absent:
            if in_ci() and board.ci == "required":
                raise RuntimeError(f"stack on {name}: missing {absent} (CI=true: no skipping)")
            print(f"embedded: SKIP stack_{name}: {', '.join(absent)} not installed "
                  f"({board.opt_in_reason or 'packages: ' + ' '.join(board.packages)})",
                  file=sys.stderr)
            skipped.append(f"stack_{name}")
            continue
        for prec in board.precisions:
            gate = f"stack_{name}_{prec}"
            try:
                entry = stack_usage.board_stack(board, folder, system, prec,
                                                out / "stack" / name / prec)
            except stack_usage.StackError as exc:
                res.setdefault("boards", {}).setdefault(name, {})[prec] = {"error": str(exc)}
                res["gates"][gate] = False
                continue
            res["gates"][gate] = True
            if name == B.DEFAULT:
                old = res.get(prec, {}).get("stack")
                entry["equals_target_figure"] = old == entry["stack"]
                res["gates"][f"stack_m4f_methods_agree_{prec}"] = old == entry["stack"]
            else:
                b = budgets.get("boards", {}).get(name, {}).get(system, {}).get(prec)
                entry["budget_exceeded"] = stack_overruns(entry, b, margin)
                res["gates"][f"stack_budget_{name}_{prec}"] = not entry["budget_exceeded"]
            res.setdefault("boards", {}).setdefault(name, {})[prec] = entry


# ---------------------------------------------------------------------------------------- pil

def _parse(text: str) -> dict:
    m = re.search(r"^pil \S+ (\w+) hash ([0-9a-f]{16}) outputs (\d+) mismatches (\d+) stack (\S+)",
                  text, re.M)
    if not m:
        raise RuntimeError(f"no PIL summary line in:\n{text[-2000:]}")
    return {"hash": m.group(2), "outputs": int(m.group(3)), "mismatches": int(m.group(4)),
            "stack": None if m.group(5) == "-" else int(m.group(5))}


def pil(system: str, out: Path) -> dict:
    need(ARM + "gcc", "qemu-system-arm", "gcc")
    folder = folder_of(system)
    build = out / "pil"
    shutil.rmtree(build, ignore_errors=True)
    build.mkdir(parents=True)
    pil_table.generate(folder, build)
    P = EMB / "pil"
    inc = ["-I", folder, "-I", build, "-I", EMB, "-I", P]
    res: dict = {"system": system, "gates": {}}
    for prec in PRECISIONS:
        kern = kernel_source(folder, system, prec)
        pf = pflags(system, prec)
        entry: dict = {}
        # Real libm on both sides (glibc on the host, newlib on the target): the kernels use
        # only correctly rounded operations (+ - * / sqrt fabs fmin fmax), so no shim is needed.
        host = build / f"host_{prec}"
        objs = []
        for src, flags in ((kern, ["-Wno-unused-parameter"]), (P / "pil_main.c", []),
                           (P / "host_io.c", []), (build / "pil_table.c", [])):
            o = build / f"h_{prec}_{Path(src).stem}.o"
            run(["gcc", *HOST_FLAGS, *pf, *flags, *inc, "-c", src, "-o", o])
            objs.append(o)
        run(["gcc", *objs, "-lm", "-o", host])
        h = _parse(run([host], check=False).stdout)
        objs = []
        for src, flags in ((kern, ["-Wno-unused-parameter"]), (P / "pil_main.c", []),
                           (P / "target_io.c", []), (build / "pil_table.c", []),
                           (EMB / "semihost.c", [])):
            o = build / f"t_{prec}_{Path(src).stem}.o"
            run([ARM + "gcc", *TARGET_FLAGS, "-DPIL_TARGET", *pf, *flags, *inc, "-c", src,
                 "-o", o])
            objs.append(o)
        elf = build / f"pil_{prec}.elf"
        run([ARM + "gcc", *CPU, "-nostartfiles", "--specs=nano.specs", "-T",
             EMB / "mps2_an386.ld", "-Wl,--gc-sections", EMB / "startup.S", *objs, "-lm",
             "-o", elf])
        t0 = time.perf_counter()
        proc = run([*QEMU, "-kernel", elf], check=False, timeout=60)
        seconds = time.perf_counter() - t0
        t = _parse(proc.stdout + proc.stderr)
        (build / f"qemu_{prec}.txt").write_text(proc.stdout + proc.stderr)
        entry.update({"host_hash": h["hash"], "target_hash": t["hash"],
                      "outputs": t["outputs"], "qemu_seconds": round(seconds, 3),
                      "target_stack_high_water_bytes": t["stack"]})
        res["gates"][f"pil_hash_{prec}"] = h["hash"] == t["hash"] and t["outputs"] > 0
        if prec == "double":   # float builds have no golden outputs
            entry.update({"host_golden_mismatches": h["mismatches"],
                          "target_golden_mismatches": t["mismatches"]})
            res["gates"]["pil_host_golden_0ulp"] = h["mismatches"] == 0
            res["gates"]["pil_target_golden_0ulp"] = t["mismatches"] == 0
        res[prec] = entry
    return res


# ----------------------------------------------------------------------------------- analysis

def library_sources(folder: Path, system: str) -> list[Path]:
    return [folder / f"{system}.c", folder / f"{system}.h",
            *(kernel_source(folder, system, b) for b in P.BUILDS), folder / f"{system}_kernels.h"]


def grep_gate(folder: Path, system: str) -> list[str]:
    """Forbidden calls and #error in the generated library sources (example.c, a host demo
    program that prints, is not part of the library)."""
    hits = []
    for path in library_sources(folder, system):
        for m in GREP.finditer(path.read_text()):
            hits.append(f"{path.name}: {m.group(0).strip()}")
    return hits


def cppcheck_wrapper(folder: Path, system: str) -> tuple[bool, str]:
    need("cppcheck")
    logs = []
    ok = True
    for prec in PRECISIONS:
        proc = run(["cppcheck", "--enable=warning,style,performance,portability",
                    "--error-exitcode=1", "--std=c99", "--inline-suppr", "--quiet",
                    *pflags(system, prec), "-I", folder, folder / f"{system}.c"], check=False)
        ok = ok and proc.returncode == 0
        logs.append(proc.stdout + proc.stderr)
    return ok, "".join(logs)


def misra_counts(folder: Path, system: str) -> dict[str, int]:
    need("cppcheck")
    counts: dict[str, int] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for src, prec in ((f"{system}.c", "double"), (f"{system}.c", "float"),
                          *((P.kernels_file(system, b), b) for b in P.BUILDS)):
            dst = Path(tmp) / prec / src
            dst.parent.mkdir(exist_ok=True)
            shutil.copy(folder / src, dst)
            for h in folder.glob("*.h"):
                shutil.copy(h, dst.parent / h.name)
            proc = run(["cppcheck", "--addon=misra", "--std=c99", "--quiet", *pflags(system, prec),
                        "--template={id}", "-I", dst.parent, dst], check=False, timeout=900)
            for line in (proc.stdout + proc.stderr).splitlines():
                m = re.match(r"^misra-c2012-(\d+\.\d+)$", line.strip())
                if m:
                    counts[m.group(1)] = counts.get(m.group(1), 0) + 1
    return dict(sorted(counts.items(), key=lambda kv: [int(x) for x in kv[0].split(".")]))


def harness_build(folder: Path, system: str, prec: str, exe: Path, std: str,
                  extra: list[str]) -> None:
    S = system.upper()
    run(["gcc", *toolchain.strict(std), "-g", *extra,
         *pflags(system, prec), f"-DSYS={system}", f"-DSYSU={S}", "-I", folder,
         ROOT / "tests" / "c" / "harness_bad_inputs.c", folder / f"{system}.c",
         kernel_source(folder, system, prec), "-lm", "-o", exe])


def harness_run(cmd: list, env: dict | None = None) -> tuple[bool, str]:
    proc = run(cmd, check=False, env=env)
    m = re.search(r"(\d+) checks, (\d+) failures", proc.stdout)
    ok = proc.returncode == 0 and m is not None and m.group(2) == "0" and int(m.group(1)) > 1000
    return ok, (m.group(0) if m else proc.stdout[-500:] + proc.stderr[-2000:])


def flag_hygiene(folder: Path, system: str, tmp: Path) -> dict:
    """The sources and the Makefile refuse unsafe math; bypassed, -ffast-math breaks 0 ULP."""
    refused = {}
    for flag in ("-ffast-math", "-Ofast", "-ffinite-math-only"):
        for src, prec in ((f"{system}.c", "double"),
                          *((P.kernels_file(system, b), b) for b in P.BUILDS)):
            proc = run(["gcc", "-std=c99", flag, *pflags(system, prec), "-I", folder, "-c",
                        folder / src, "-o", tmp / "x.o"], check=False)
            refused[f"{src} {flag}"] = proc.returncode != 0 and "refuses_fast_math" in proc.stderr
        proc = run(["make", "-s", "-C", folder, f"BUILD={tmp / 'mk'}", f"OPT=-O2 {flag}"],
                   check=False)
        refused[f"Makefile {flag}"] = proc.returncode != 0 and "IEEE 754" in proc.stderr
    return {"refused": refused, "fast_math_breaks_0ulp": fast_math_tripwire(folder, system, tmp)}


# Run in a child process: a shared object linked with -ffast-math brings crtfastmath, whose
# constructor switches the loading process to flush-to-zero / denormals-are-zero for good (it
# did so to the whole test session, which then flushed float subnormals to zero).
_TRIPWIRE = """
import sys
sys.path.insert(0, sys.argv[1])
from pathlib import Path
from elsync.derive.codegen.errors import SelftestError
from elsync.derive.codegen.selftest import KernelLib, back_to_back, shared_object
folder, so = Path(sys.argv[2]), Path(sys.argv[3])
lib = KernelLib(shared_object(folder, so, False, ["-ffast-math", sys.argv[4]]), False)
try:
    back_to_back(folder, lib)
    print("0ulp-held")
except SelftestError as exc:
    print("golden-broken" if "golden" in str(exc) else "other-error")
"""


def fast_math_tripwire(folder: Path, system: str, tmp: Path) -> bool:
    """The bypass (-ffast-math with <SYS>_UNSAFE_ALLOW_FAST_MATH) compiles, and the 0-ULP
    back-to-back check against the golden vectors must then fail (in a child process)."""
    proc = run([sys.executable, "-c", _TRIPWIRE, str(ROOT), str(folder), str(tmp / "fast_math.so"),
                f"-D{system.upper()}_UNSAFE_ALLOW_FAST_MATH"], check=False)
    return proc.returncode == 0 and proc.stdout.strip().endswith("golden-broken")


def analysis(system: str, out: Path) -> dict:
    folder = folder_of(system)
    res: dict = {"system": system, "gates": {}, "analysis": {}}
    A = res["analysis"]
    G = res["gates"]
    skipped: list[str] = []

    def gate(name: str, fn):
        try:
            return fn()
        except Missing as exc:
            if in_ci():
                raise RuntimeError(f"gate {name}: missing tool {exc} (CI=true: no skipping)") \
                    from exc
            print(f"embedded: SKIP {name}: {exc} not installed", file=sys.stderr)
            skipped.append(name)
            return None

    hits = grep_gate(folder, system)
    A["grep_hits"] = hits
    G["grep_no_heap_printf_error"] = not hits

    def cpp():
        ok, log = cppcheck_wrapper(folder, system)
        A["cppcheck_log"] = log.strip()
        G["cppcheck_wrapper"] = ok
    gate("cppcheck_wrapper", cpp)

    def misra():
        counts = misra_counts(folder, system)
        base = json.loads((EMB / "misra_baseline.json").read_text()).get(system, {})
        new, forbidden = misra_verdict(counts, base)
        A["misra_counts"] = counts
        A["misra_new_rules"] = new
        A["misra_forbidden_rules"] = forbidden
        A["misra_increased"] = {r: [base[r], n] for r, n in counts.items()
                                if r in base and n > base[r]}
        G["misra_baseline"] = not new and not forbidden
    gate("misra_baseline", misra)

    with tempfile.TemporaryDirectory() as tmpd:
        tmp = Path(tmpd)

        def sanitizers():
            need("gcc")
            ok_all, notes = True, {}
            for prec in PRECISIONS:
                exe = tmp / f"asan_{prec}"
                harness_build(folder, system, prec, exe, "c99",
                              ["-O1", "-fsanitize=address,undefined", "-fno-sanitize-recover=all",
                               "-fno-omit-frame-pointer"])
                ok, note = harness_run([exe], env={**os.environ, "ASAN_OPTIONS": "detect_leaks=1",
                                                   "UBSAN_OPTIONS": "halt_on_error=1"})
                ok_all, notes[prec] = ok_all and ok, note
            A["sanitizers"] = notes
            G["asan_ubsan"] = ok_all
        gate("asan_ubsan", sanitizers)

        def valgrind():
            need("gcc", "valgrind")
            ok_all, notes = True, {}
            for prec in PRECISIONS:
                exe = tmp / f"vg_{prec}"
                harness_build(folder, system, prec, exe, "c99", ["-O1"])
                ok, note = harness_run(["valgrind", "-q", "--error-exitcode=99",
                                        "--leak-check=full", "--track-origins=yes", exe])
                ok_all, notes[prec] = ok_all and ok, note
            A["valgrind"] = notes
            G["valgrind"] = ok_all
        gate("valgrind", valgrind)

        def matrix():
            need("gcc")
            ok_all, notes = True, {}
            for std in ("c89", "c99"):
                for prec in PRECISIONS:
                    exe = tmp / f"m_{std}_{prec}"
                    harness_build(folder, system, prec, exe, std, ["-O2"])
                    ok, note = harness_run([exe])
                    ok_all, notes[f"{std}_{prec}"] = ok_all and ok, note
            A["bad_input_matrix"] = notes
            G["bad_input_matrix_c89_c99"] = ok_all
        gate("bad_input_matrix_c89_c99", matrix)

        def c89_target():
            need(ARM + "gcc")
            for prec in PRECISIONS:
                for src in (folder / f"{system}.c", kernel_source(folder, system, prec)):
                    run([ARM + "gcc", *CPU, *toolchain.strict("c89"),
                         "-Wno-unused-parameter", "-O2", *pflags(system, prec), "-I", folder,
                         "-c", src, "-o", tmp / "c89.o"])
            G["c89_target_compile"] = True
        gate("c89_target_compile", c89_target)

        def hygiene():
            need("gcc", "make")
            h = flag_hygiene(folder, system, tmp)
            A["flag_hygiene"] = h
            G["flags_refuse_fast_math"] = all(h["refused"].values())
            G["fast_math_tripwire"] = h["fast_math_breaks_0ulp"]
        gate("flags_refuse_fast_math", hygiene)
    res["skipped"] = skipped
    return res


# ------------------------------------------------------------------------------------- report

def merge(out: Path, part: dict) -> dict:
    path = out / "report.json"
    report = json.loads(path.read_text()) if path.exists() else {}
    if report.get("system") not in (None, part["system"]):
        report = {}
    report["system"] = part["system"]
    for prec in PRECISIONS:
        if prec in part:
            report.setdefault(prec, {}).update(part[prec])
    report.setdefault("gates", {}).update(part.get("gates", {}))
    for board, per in part.get("boards", {}).items():
        report.setdefault("boards", {}).setdefault(board, {}).update(per)
    if "analysis" in part:
        report["analysis"] = part["analysis"]
    skipped = set(report.get("skipped", [])) - set(part.get("gates", {}))
    report["skipped"] = sorted(skipped | set(part.get("skipped", [])))
    out.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report, indent=2, sort_keys=True) + "\n")
    (out / "report.md").write_text(markdown(report))
    return report


def merge_section(out: Path, system: str, section: str, board: str, precision: str,
                  entry: dict) -> None:
    """Record a per-board figure in report.json / report.md under
    ``<section>.<board>.<precision>`` (``bad_inputs``: embedded/tools/bad_input_probe.py)."""
    path = out / "report.json"
    report = json.loads(path.read_text()) if path.exists() else {}
    if report.get("system") not in (None, system):
        report = {}
    report["system"] = system
    report.setdefault(section, {}).setdefault(board, {})[precision] = entry
    out.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report, indent=2, sort_keys=True) + "\n")
    (out / "report.md").write_text(markdown(report))


def merge_closed_loop(out: Path, system: str, board: str, precision: str, entry: dict) -> None:
    """Record a closed-loop PIL run (embedded/tools/pil_loop.py) in report.json / report.md
    under ``closed_loop.<board>.<precision>``."""
    path = out / "report.json"
    report = json.loads(path.read_text()) if path.exists() else {}
    if report.get("system") not in (None, system):
        report = {}
    report["system"] = system
    report.setdefault("closed_loop", {}).setdefault(board, {})[precision] = entry
    out.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report, indent=2, sort_keys=True) + "\n")
    (out / "report.md").write_text(markdown(report))


def markdown(r: dict) -> str:
    lines = [f"# Embedded gates: {r['system']}", ""]
    keys = ("host_hash", "target_hash", "text_bytes", "data_bytes", "bss_bytes",
            "max_stack_bytes", "target_stack_high_water_bytes", "qemu_seconds",
            "host_golden_mismatches", "target_golden_mismatches")
    lines += ["| | double | float |", "|---|---|---|"]
    for k in keys:
        d, f = r.get("double", {}).get(k, "-"), r.get("float", {}).get(k, "-")
        lines.append(f"| {k} | {d} | {f} |")
    lines += ["", "## Gates", ""]
    for name, ok in sorted(r.get("gates", {}).items()):
        lines.append(f"- {'PASS' if ok else 'FAIL'} {name}")
    for name in r.get("skipped", []):
        lines.append(f"- SKIP {name} (tool missing)")
    misra = r.get("analysis", {}).get("misra_counts")
    if misra:
        lines += ["", "## MISRA C:2012 (cppcheck addon), findings per rule", "",
                  ", ".join(f"{k}: {v}" for k, v in misra.items())]
    loops = r.get("closed_loop", {})
    if loops:
        lines += ["", "## Closed loop on the boards (make pil)", "",
                  "| board | precision | scenario | rate Hz | periods | PIL = SIL | wall s | "
                  "leader / follower instructions per step (max) | overruns |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for board, per in sorted(loops.items()):
            for prec, e in sorted(per.items()):
                ins = e.get("instructions") or {}
                cost = (f"{ins.get('leader', '-')} / {ins.get('follower', '-')}" if ins
                        else "-")
                lines.append(f"| {board} | {prec} | {e.get('scenario')} | {e.get('rate_hz')} | "
                             f"{e.get('periods')} | {e.get('digest_equal')} | "
                             f"{e.get('pil_wall_s')} | {cost} | {e.get('overruns', '-')} |")
    per_board = r.get("boards", {})
    if per_board:
        lines += ["", "## Worst-case stack per board (bytes; stack_usage.py, the board's flags)",
                  "", "| board | precision | max | leader_step | follower_step |",
                  "|---|---|---|---|---|"]
        for board, per in sorted(per_board.items()):
            for prec, e in sorted(per.items()):
                s = e.get("stack", {})
                lines.append(f"| {board} | {prec} | {e.get('max_stack_bytes', e.get('error'))} | "
                             f"{s.get(r['system'] + '_leader_step', '-')} | "
                             f"{s.get(r['system'] + '_follower_step', '-')} |")
    bad = r.get("bad_inputs", {})
    if bad:
        lines += ["", "## Bad-input matrix under the probe (guest instructions per call)", "",
                  "| board | precision | entry | calls | typical (nominal) | worst | worst class |",
                  "|---|---|---|---|---|---|---|"]
        for board, per in sorted(bad.items()):
            for prec, e in sorted(per.items()):
                for entry, x in e.get("entries", {}).items():
                    lines.append(f"| {board} | {prec} | {entry} | {x['calls']} | "
                                 f"{x['typical']} | {x['worst']} | {x['worst_class']} |")
    stack = r.get("double", {}).get("stack")
    if stack:
        lines += ["", "## Worst-case stack per entry point (bytes, double / float)", ""]
        fstack = r.get("float", {}).get("stack", {})
        for e, v in stack.items():
            lines.append(f"- {e}: {v} / {fstack.get(e, '-')}")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("command", choices=("target", "pil", "analysis"))
    ap.add_argument("--system", default="spacecraft")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "target")
    a = ap.parse_args(argv)
    fn = {"target": target, "pil": pil, "analysis": analysis}[a.command]
    try:
        part = fn(a.system, a.out)
    except Missing as exc:
        if in_ci():
            print(f"embedded: {a.command}: missing tool {exc} (CI=true: no skipping)",
                  file=sys.stderr)
            return 1
        print(f"embedded: SKIP {a.command}: {exc} not installed", file=sys.stderr)
        merge(a.out, {"system": a.system, "skipped": [a.command]})
        return 0
    report = merge(a.out, part)
    failed = sorted(k for k, v in part.get("gates", {}).items() if not v)
    for k, v in sorted(part.get("gates", {}).items()):
        print(f"  {'PASS' if v else 'FAIL'} {k}")
    print(f"embedded {a.command}: {a.out / 'report.json'}")
    if a.command == "pil":
        for prec in PRECISIONS:
            e = report.get(prec, {})
            print(f"  {prec}: host {e.get('host_hash')} target {e.get('target_hash')}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
