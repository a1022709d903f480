"""Cycle estimates of the generated kernels on a board's CPU model (issue 22): each kernel's
straight-line body (the board's compiler with its flags, ``-S``) through llvm-mca's scheduling
model, one iteration: its instructions and estimated cycles. QEMU counts instructions, not
cycles; this is the estimate next to the count. Boards name their model (``mca_cpu``).

LLVM 14's models accept a few mnemonics short of what gcc emits, so the text fed to llvm-mca
(only that) is rewritten per model, each rewrite counted in the result:

- ``cortex-m7``: the model has no ``vcmpe`` (compare raising Invalid on a quiet NaN too); it
  becomes ``vcmp`` of the same precision, the same FPU compare class with the same latency
  (Arm Cortex-M7 TRM / Software Optimization Guide: VCMP and VCMPE are one entry). It has no
  ``it`` either: the ``it`` becomes a ``nop`` (one issue slot, so the instruction count is
  gcc's) and the instructions it predicates lose their condition (counted as executed: an
  upper bound on the straight line).
- RISC-V (``sifive-7-rv32``, ``rocket-rv32``): no rewrite; the ISA extensions come from the
  board's ``-march`` (``rv32imafdc`` -> ``+m,+a,+f,+d,+c``).
"""

from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import boards as B

from elsync.derive import precision as P

_COND = ("eq", "ne", "cs", "hs", "cc", "lo", "mi", "pl", "vs", "vc", "hi", "ls", "ge", "lt",
         "gt", "le", "al")
_INVERSE = {"eq": "ne", "ne": "eq", "cs": "cc", "hs": "lo", "cc": "cs", "lo": "hs", "mi": "pl",
            "pl": "mi", "vs": "vc", "vc": "vs", "hi": "ls", "ls": "hi", "ge": "lt", "lt": "ge",
            "gt": "le", "le": "gt", "al": "al"}
_IT = re.compile(r"^\s*i(t[te]{0,3})\s+(\w+)\s*$")


def _strip_cond(line: str, cond: str) -> str:
    """``vmovhi.f64 d4, d2`` -> ``vmov.f64 d4, d2`` (the condition of an IT block)."""
    m = re.match(r"^(\s*)([a-z0-9]+)((?:\.[a-z0-9]+)*)(\s.*)?$", line)
    if not m or not m.group(2).endswith(cond):
        return line
    return f"{m.group(1)}{m.group(2)[:-len(cond)]}{m.group(3)}{m.group(4) or ''}"


def rewrite_m7(lines: list[str]) -> tuple[list[str], dict[str, int]]:
    """The Cortex-M7 rewrites above; (lines, {rewrite: count})."""
    out: list[str] = []
    counts = {"vcmpe->vcmp": 0, "it->nop": 0}
    pending: list[str] = []
    for ln in lines:
        m = _IT.match(ln)
        if m:
            first = m.group(2)
            pending = [first if c == "t" else _INVERSE[first] for c in m.group(1)]
            out.append("\tnop")
            counts["it->nop"] += 1
            continue
        if pending:
            ln = _strip_cond(ln, pending.pop(0))
        if re.match(r"^\s*vcmpe\.", ln):
            ln = re.sub(r"vcmpe\.", "vcmp.", ln, count=1)
            counts["vcmpe->vcmp"] += 1
        out.append(ln)
    return out, counts


REWRITES = {"cortex-m7": rewrite_m7}


def mca_target(board: B.Board) -> list[str]:
    """llvm-mca's -mtriple / -mcpu / -mattr for the board."""
    if board.arch == "riscv":
        march = next((f.split("=", 1)[1] for f in board.cflags if f.startswith("-march=")),
                     "rv32i")
        ext = re.match(r"rv(?:32|64)[ig]?([a-z]*)", march)
        attrs = ",".join(f"+{c}" for c in (ext.group(1) if ext else ""))
        return ["-mtriple=riscv32-unknown-elf", f"-mcpu={board.mca_cpu}",
                *([f"-mattr={attrs}"] if attrs else [])]
    return ["-mtriple=thumbv7em-none-eabihf", f"-mcpu={board.mca_cpu}"]


def kernel_cycles(board: B.Board, folder: Path, system: str,
                  precision: str) -> dict[str, dict[str, float]]:
    """{kernel: {instructions, cycles, rewrites}} of every kernel of ``system`` on ``board``'s
    model; {} when the board names no model, llvm-mca is missing, or the build is soft-float
    (``precision`` not among the board's hardware precisions: the kernel body is calls into
    libgcc, which llvm-mca does not follow)."""
    if (not board.mca_cpu or shutil.which("llvm-mca") is None
            or precision not in board.hardware_precisions):
        return {}
    kern = folder / P.kernels_file(system, precision)
    flags = P.defines(system, precision)
    rewrite = REWRITES.get(board.mca_cpu)
    with tempfile.TemporaryDirectory() as tmp:
        asm = Path(tmp) / "k.s"
        subprocess.run([board.cc, *board.cflags, "-O2", "-ffp-contract=off", *flags, "-I",
                        str(folder), "-S", "-o", str(asm), str(kern)], check=True,
                       capture_output=True)
        text = asm.read_text()
        out = {}
        for name in re.findall(rf"^({system}_kernel_\w+):$", text, re.M):
            body = text.split(f"\n{name}:\n", 1)[1].split(f"\t.size\t{name},", 1)[0]
            lines = [ln for ln in body.splitlines()
                     if ln.strip() and not re.match(r"\s*\.[a-z]", ln)
                     and not re.match(r"[.\w]+:$", ln)]
            counts: dict[str, int] = {}
            if rewrite is not None:
                lines, counts = rewrite(lines)
            src = Path(tmp) / f"{name}.s"
            src.write_text("\n".join(lines) + "\n")
            proc = subprocess.run(["llvm-mca", *mca_target(board), "-iterations=1", str(src)],
                                  capture_output=True, text=True)
            m_i = re.search(r"^Instructions:\s+(\d+)", proc.stdout, re.M)
            m_c = re.search(r"^Total Cycles:\s+(\d+)", proc.stdout, re.M)
            if proc.returncode == 0 and m_i and m_c:
                out[name] = {"instructions": float(m_i.group(1)),
                             "cycles": float(m_c.group(1)), "rewrites": counts}
        return out


def step_cycles(kc: dict, system: str, instructions: dict[str, int]) -> dict[str, float]:
    """Estimated cycles per ``<role>_step`` call: the counted guest instructions times the
    cycles per instruction of the role's fused kernel on the model (the kernel is most of a
    step; the wrapper's checks are taken at the kernel's rate)."""
    out = {}
    for role in ("leader", "follower"):
        k = kc.get(f"{system}_kernel_{role}_control_rates")
        if k and role + "_step" in instructions:
            out[role + "_step"] = round(instructions[role + "_step"] * k["cycles"]
                                        / k["instructions"])
    return out
