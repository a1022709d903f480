"""Static worst-case stack per public entry point on every board (issue 22).

For a board (``embedded/boards/<name>.toml``) and a precision: the library (wrapper + kernels) is
compiled with the board's ``cflags`` and ``-fstack-usage -fcallgraph-info=su``; the frames of
the library's functions are gcc's ``.su`` figures (every one must be ``static``), their calls
gcc's ``.ci`` call graph. An image linking every entry point with the board's start-up, C
library and libgcc (``-lm``) is disassembled (``objdump -d``) for the calls and frames of the
functions outside the library (``sqrt``, ``memcpy``, ``__aeabi_dmul``...: pushes and ``sp``
decrements on ARM, ``addi sp,sp,-N`` on RISC-V) and for the calls gcc's graph does not list
(libcalls). Worst case of an entry = own frame + the deepest callee chain. A cycle (recursion)
or an indirect call (a function pointer: gcc's ``__indirect_call`` node, ``blx rN`` on ARM,
``jalr`` on RISC-V) reachable from an entry point is an error.

    python embedded/tools/stack_usage.py --board mps2_an500 --precision double [--system S]
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import boards as B  # noqa: E402

from elsync.derive import precision as P  # noqa: E402
from elsync.derive.codegen import toolchain  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
INDIRECT = "__indirect_call"


class StackError(RuntimeError):
    """Recursion, a function pointer or a dynamic frame where a static bound is required."""


def _run(cmd: list, cwd: Path | None = None) -> str:
    proc = subprocess.run([str(c) for c in cmd], cwd=cwd, capture_output=True, text=True,
                          check=False)
    if proc.returncode != 0:
        raise RuntimeError(" ".join(map(str, cmd)) + "\n" + proc.stderr[-3000:])
    return proc.stdout


def compile_library(board: B.Board, folder: Path, system: str, precision: str,
                    build: Path) -> list[Path]:
    """Wrapper + kernels with the board's flags, ``.su`` and ``.ci`` next to the objects."""
    build.mkdir(parents=True, exist_ok=True)
    folder, build = folder.resolve(), build.resolve()
    objs = []
    for src in (folder / f"{system}.c", folder / P.kernels_file(system, precision)):
        obj = build / (src.stem + ".o")
        extra = ["-Wno-unused-parameter"] if "_kernels" in src.name else []
        _run([board.cc, *board.cflags, *toolchain.OPT, *toolchain.STRICT, "-ffunction-sections",
              "-fdata-sections", *extra, *P.defines(system, precision), "-fstack-usage",
              "-fcallgraph-info=su", "-I", folder, "-c", src, "-o", obj], cwd=build)
        objs.append(obj)
    return objs


def su_frames(build: Path) -> dict[str, tuple[int, str]]:
    """{function: (bytes, kind)} from gcc's ``.su`` files (kind: static, dynamic, bounded)."""
    frames = {}
    for su in sorted(build.glob("*.su")):
        for line in su.read_text().splitlines():
            loc, size, kind = line.rsplit("\t", 2)
            frames[loc.rsplit(":", 1)[-1]] = (int(size), kind)
    return frames


_NODE_TITLE = re.compile(r'title: "(?:[^"]*:)?([^":]+)"')
_EDGE = re.compile(r'edge: \{ sourcename: "(?:[^"]*:)?([^":]+)" targetname: "(?:[^"]*:)?([^":]+)"')


def ci_calls(build: Path) -> dict[str, set[str]]:
    """Caller -> callees from gcc's ``.ci`` files (VCG); ``__indirect_call`` for a pointer."""
    calls: dict[str, set[str]] = {}
    for ci in sorted(build.glob("*.ci")):
        for m in _EDGE.finditer(ci.read_text()):
            calls.setdefault(m.group(1), set()).add(m.group(2))
    return calls


def exported(board: B.Board, objs: list[Path]) -> list[str]:
    out = _run([board.tool_prefix + "nm", "-g", "--defined-only", *objs])
    return sorted({ln.split()[2] for ln in out.splitlines()
                   if len(ln.split()) == 3 and ln.split()[1] == "T"})


def link_image(board: B.Board, objs: list[Path], entries: list[str], out: Path) -> Path:
    """Start-up + library + C library + libgcc, keeping every entry point."""
    main = out.parent / "stack_main.c"
    main.write_text("int main(void);\nint main(void) { return 0; }\n")
    _run([board.cc, *board.cflags, "-O2", *board.ldflags, "-T", board.linker_script,
          "-Wl,--gc-sections", *(f"-Wl,--undefined={e}" for e in entries), "-I",
          board.startup.parent, board.startup, board.semihost, main, *objs, "-lm", "-o", out])
    return out


_FUNC = re.compile(r"^([0-9a-f]+) <([^>]+)>:$")
# ARM (Thumb-2): calls and branches into another function (libgcc's shared tails branch into
# the middle of a neighbour, <f+0x..>: all of f's frame is counted)
_ARM_CALL = re.compile(r"\t(?:bl|blx|b|beq|bne|bgt|blt|bge|ble|bhi|bls|bcc|bcs|bmi|bpl)"
                       r"(?:\.w|\.n)?\s+[0-9a-f]+ <([^>+]+)(?:\+0x[0-9a-f]+)?>")
_ARM_PUSH = re.compile(r"\t(?:push|stmdb|vpush|vstmdb)(?:\.w)?\s+(?:sp!,\s*)?\{([^}]*)\}")
_ARM_SUB = re.compile(r"\tsub(?:w|\.w)?\s+sp,\s*(?:sp,\s*)?#(\d+)")
_ARM_STR_PRE = re.compile(r"\tstr(?:d)?(?:\.w)?\s+[^\[]*\[sp,\s*#-(\d+)\]!")
_ARM_DYN = re.compile(r"\t(?:sub|add)(?:\.w)?\s+sp,\s*(?:sp,\s*)?r\d+|\tmov\s+sp,\s*r\d+")
_ARM_INDIRECT = re.compile(r"\tblx\s+r\d+")
# RISC-V: jal (call) and j / branches (tail) to another function; frames by addi sp,sp,-N
_RV_CALL = re.compile(r"\t(?:jal|j|call|tail|beq|bne|blt|bge|bltu|bgeu|beqz|bnez)\s+"
                      r"(?:[a-z0-9]+,\s*)*[0-9a-f]+ <([^>+]+)(?:\+0x[0-9a-f]+)?>")
_RV_SUB = re.compile(r"\t(?:c\.)?addi?(?:16sp)?\s+sp,\s*sp,\s*-(\d+)")
_RV_LI = re.compile(r"\t(?:li|lui)\s+(\w+),\s*(-?\d+)")
_RV_ADDSP = re.compile(r"\t(?:add|sub)\s+sp,\s*sp,\s*([a-z]\w*)$")
_RV_INDIRECT = re.compile(r"\t(?:jalr|c\.jalr)\s+(?!zero\b)")


def _arm_regs(text: str) -> int:
    n = 0
    for part in text.split(","):
        part = part.strip()
        m = re.match(r"([rsd])(\d+)-[rsd](\d+)$", part)
        width = 8 if part.startswith("d") else 4
        n += (int(m.group(3)) - int(m.group(2)) + 1) * width if m else width
    return n


def objdump_graph(board: B.Board, elf: Path) -> tuple[dict[str, int], dict[str, set[str]],
                                                       set[str], set[str]]:
    """(own frame, callees, functions with a dynamic sp change, functions with an indirect call)
    of every function of the image, from its disassembly."""
    text = _run([board.tool_prefix + "objdump", "-d", "--no-show-raw-insn", elf])
    frames: dict[str, int] = {}
    calls: dict[str, set[str]] = {}
    dynamic: set[str] = set()
    indirect: set[str] = set()
    fn = None
    regs: dict[str, int] = {}
    for line in text.splitlines():
        m = _FUNC.match(line)
        if m:
            fn = m.group(2)
            frames.setdefault(fn, 0)
            calls.setdefault(fn, set())
            regs = {}
            continue
        if fn is None or "\t" not in line:
            continue
        if board.arch == "arm":
            c = _ARM_CALL.search(line)
            if c and c.group(1) != fn:
                calls[fn].add(c.group(1))
            for rx, weight in ((_ARM_PUSH, None), (_ARM_SUB, 1), (_ARM_STR_PRE, 1)):
                s = rx.search(line)
                if s:
                    frames[fn] += _arm_regs(s.group(1)) if weight is None else int(s.group(1))
            if _ARM_DYN.search(line) and not line.rstrip().endswith(("r7", "fp")):
                dynamic.add(fn)
            if _ARM_INDIRECT.search(line):
                indirect.add(fn)
        else:
            c = _RV_CALL.search(line)
            if c and c.group(1) != fn:
                calls[fn].add(c.group(1))
            s = _RV_SUB.search(line)
            if s:
                frames[fn] += int(s.group(1))
            li = _RV_LI.search(line)
            if li:
                regs[li.group(1)] = int(li.group(2))
            a = _RV_ADDSP.search(line)
            if a:
                v = regs.get(a.group(1))
                if v is not None and v < 0 and "add" in line.split()[0]:
                    frames[fn] += -v
                elif v is None:
                    dynamic.add(fn)
            if _RV_INDIRECT.search(line):
                indirect.add(fn)
    return frames, calls, dynamic, indirect


def reachable(entries: list[str], calls: dict[str, set[str]]) -> set[str]:
    seen: set[str] = set()
    todo = list(entries)
    while todo:
        f = todo.pop()
        if f not in seen:
            seen.add(f)
            todo.extend(calls.get(f, ()))
    return seen


def worst_path(entry: str, frames: dict[str, int],
               calls: dict[str, set[str]]) -> tuple[int, list[str]]:
    """(own frame + deepest callee chain, that chain); a cycle (recursion) is a StackError."""
    memo: dict[str, tuple[int, list[str]]] = {}

    def visit(f: str, path: tuple[str, ...]) -> tuple[int, list[str]]:
        if f in path:
            raise StackError(f"call-graph cycle (recursion): {' -> '.join(path + (f,))}")
        if f not in memo:
            best: tuple[int, list[str]] = (0, [])
            for c in sorted(calls.get(f, ())):
                if c in frames:
                    best = max(best, visit(c, path + (f,)), key=lambda t: t[0])
            memo[f] = (frames.get(f, 0) + best[0], [f, *best[1]])
        return memo[f]

    return visit(entry, ())


def board_stack(board: B.Board, folder: Path, system: str, precision: str,
                build: Path) -> dict:
    """Worst-case stack of every exported function of ``system``'s library on ``board``:
    {max_stack_bytes, stack: {entry: bytes}, deepest: {entry: [chain]}, frames_from, ...}."""
    if precision not in board.precisions:
        raise StackError(f"board {board.name} builds {list(board.precisions)}, not {precision}")
    shutil.rmtree(build, ignore_errors=True)
    objs = compile_library(board, folder, system, precision, build)
    entries = exported(board, objs)
    su = su_frames(build)
    graph = ci_calls(build)
    elf = link_image(board, objs, entries, build / "stack.elf")
    frames, calls, dynamic, indirect = objdump_graph(board, elf)
    for name, (size, _kind) in su.items():     # gcc's figure for the library's own functions
        clones = [f for f in frames if f.startswith(name + ".")]  # .su: f.constprop, nm: .0
        for f in [name] if name in frames or not clones else clones:
            frames[f] = size
    for f, cs in graph.items():                 # gcc's graph in addition to the disassembly's
        calls.setdefault(f, set()).update(cs)
    reach = reachable(entries, calls)
    pointers = sorted(f for f in reach if INDIRECT in calls.get(f, ()) or f in indirect)
    if pointers:
        raise StackError(f"{board.name} {precision}: indirect call (function pointer) in "
                         f"{', '.join(pointers)}")
    unbounded = sorted(n for n, (_, kind) in su.items() if kind != "static")
    dyn = sorted((set(unbounded) | dynamic) & reach)
    if dyn:
        raise StackError(f"{board.name} {precision}: no static frame for {', '.join(dyn)}")
    stack, deepest = {}, {}
    for e in entries:
        stack[e], deepest[e] = worst_path(e, frames, calls)
    outside = sorted(f for f in reach if f not in su)
    return {"board": board.name, "precision": precision, "max_stack_bytes": max(stack.values()),
            "stack": stack, "deepest": deepest, "outside_library": outside,
            "cflags": list(board.cflags)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--board", default=B.DEFAULT)
    ap.add_argument("--precision", choices=B.PRECISIONS, default="float")
    ap.add_argument("--system", default="spacecraft")
    a = ap.parse_args(argv)
    board = B.load(a.board)
    with tempfile.TemporaryDirectory() as tmp:
        r = board_stack(board, ROOT / "generated" / a.system, a.system, a.precision,
                        Path(tmp) / "b")
    print(json.dumps(r, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
