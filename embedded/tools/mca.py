"""Cycle estimates of the generated kernels on a board's CPU model (issue 22): each kernel's
straight-line body (arm-none-eabi-gcc -S with the board's flags) through llvm-mca's scheduling
model, one iteration: its instructions and estimated cycles. QEMU counts instructions, not
cycles; this is the estimate next to the count. Boards name their model (``mca_cpu``); LLVM 14's
Cortex-M7 model lacks vcmpe, so only the M4 is estimated here."""

from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import boards as B

from elsync.derive import precision as P


def kernel_cycles(board: B.Board, folder: Path, system: str, precision: str,
                  mtriple: str = "thumbv7em-none-eabihf") -> dict[str, dict[str, float]]:
    """{kernel: {instructions, cycles}} of every kernel of ``system`` on ``board``'s model;
    {} when the board names no model or llvm-mca is missing."""
    if not board.mca_cpu or shutil.which("llvm-mca") is None:
        return {}
    kern = folder / P.kernels_file(system, precision)
    flags = P.defines(system, precision)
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
            src = Path(tmp) / f"{name}.s"
            src.write_text("\n".join(lines) + "\n")
            proc = subprocess.run(["llvm-mca", f"-mtriple={mtriple}", f"-mcpu={board.mca_cpu}",
                                   "-iterations=1", str(src)], capture_output=True, text=True)
            m_i = re.search(r"^Instructions:\s+(\d+)", proc.stdout, re.M)
            m_c = re.search(r"^Total Cycles:\s+(\d+)", proc.stdout, re.M)
            if proc.returncode == 0 and m_i and m_c:
                out[name] = {"instructions": float(m_i.group(1)), "cycles": float(m_c.group(1))}
        return out
