"""Self-test of a generated library folder: compile, symbols, example, golden back-to-back.

Needs a C compiler (``cc``/``gcc``), ``make``, ``nm`` and ``ar``; no CasADi (the golden files
carry CasADi's outputs). Raises :class:`SelftestError` naming the failing stage.
"""

from __future__ import annotations

import ctypes
import os
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from . import golden
from .errors import SelftestError

STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]
OPT = ["-O2", "-ffp-contract=off"]
FORBIDDEN = ("malloc", "calloc", "realloc", "free", "printf", "fprintf", "puts", "abort", "exit")
LIBM = {"sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "exp", "log",
        "sqrt", "pow", "fabs", "fmin", "fmax", "floor", "ceil", "copysign", "erf"}
FLOAT_RTOL = 1e-5


def _cc() -> str:
    return os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc") or "cc"


# make variables of a calling make (``make derive SYSTEM=`` exports them through MAKEFLAGS):
# they must not steer the generated Makefile's sub-make.
MAKE_VARS = ("MAKEFLAGS", "MFLAGS", "MAKEOVERRIDES", "MAKELEVEL", "GNUMAKEFLAGS", "MAKEFILES")


def isolated_env() -> dict[str, str]:
    """The environment without the caller's make variables."""
    return {k: v for k, v in os.environ.items() if k not in MAKE_VARS}


def _run(cmd: list[str], stage: str, folder: Path, cwd: Path | None = None) -> str:
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, env=isolated_env())
    if proc.returncode != 0:
        raise SelftestError(folder, stage, f"{' '.join(cmd)}\n{proc.stdout}{proc.stderr}")
    return proc.stdout


def system_of(folder: Path) -> str:
    """The system name (from ``<system>_kernels.h``)."""
    heads = sorted(Path(folder).glob("*_kernels.h"))
    if len(heads) != 1:
        raise SelftestError(folder, "layout", "expected exactly one <system>_kernels.h")
    return heads[0].name[: -len("_kernels.h")]


def shared_object(folder: Path, out: Path, single: bool, extra: list[str] | None = None) -> Path:
    """Build wrapper + kernels (double or float) as a shared object for ctypes."""
    system = system_of(folder)
    kern = folder / f"{system}_kernels{'_f32' if single else ''}.c"
    flags = STRICT + OPT + ["-fPIC", "-shared"] + (extra or [])
    if single:
        flags.append(f"-D{system.upper()}_FLOAT32")
    _run([_cc(), *flags, "-I", str(folder), str(folder / f"{system}.c"), str(kern), "-lm",
          "-o", str(out)], "compile", folder)
    return out


class KernelLib:
    """ctypes access to the kernels of a shared object: ``call(kernel, flat_inputs, out_sizes)``."""

    def __init__(self, path: Path, single: bool) -> None:
        self.lib = ctypes.CDLL(str(path))
        self.ctype = ctypes.c_float if single else ctypes.c_double
        self.dtype = np.float32 if single else np.float64

    def call(self, kernel: str, inputs: list[np.ndarray], out_sizes: list[int]) -> list[np.ndarray]:
        """Evaluate ``kernel``; inputs/outputs are flat column-major arrays."""
        P = ctypes.POINTER(self.ctype)
        ins = [np.ascontiguousarray(x, dtype=self.dtype) for x in inputs]
        outs = [np.zeros(k, dtype=self.dtype) for k in out_sizes]
        arg = (P * (len(ins) + 8))(*[x.ctypes.data_as(P) for x in ins])
        res = (P * (len(outs) + 8))(*[y.ctypes.data_as(P) for y in outs])
        iw = (ctypes.c_int * 64)()
        w = (self.ctype * 4096)()
        fn = getattr(self.lib, kernel)
        fn.restype = ctypes.c_int
        if fn(arg, res, iw, w, 0) != 0:
            raise RuntimeError(f"{kernel} returned non-zero")
        return outs


def _layout_sizes(path: Path, io: str) -> list[int]:
    for line in path.read_text().splitlines():
        if line.startswith(f"# {io}: "):
            return [int(a) * int(b) for a, b in re.findall(r"\[(\d+)x(\d+)\]", line)]
    raise SelftestError(path, "golden", f"no '# {io}:' layout line")


def _split(flat: list[float], sizes: list[int]) -> list[np.ndarray]:
    out, k = [], 0
    for s in sizes:
        out.append(np.array(flat[k:k + s]))
        k += s
    return out


def back_to_back(folder: Path, lib: KernelLib, flib: KernelLib | None = None) -> dict:
    """Compare every golden file with the C kernels: bits (double); float build vs double build
    on the float-rounded inputs: max |f - d| / max |d|, both maxima over all of a kernel's
    vectors and outputs (error relative to full scale; per vector it is cancellation-limited)."""
    vectors, worst_rel = 0, 0.0
    per: dict[str, float] = {}
    for path in sorted((folder / "golden").glob("*.txt")):
        kernel, rows = golden.read(path)
        in_sizes, out_sizes = _layout_sizes(path, "in"), _layout_sizes(path, "out")
        err, scale = 0.0, 1e-30
        for flat_in, flat_out in rows:
            ins = _split(flat_in, in_sizes)
            got = np.concatenate(lib.call(kernel, ins, out_sizes))
            want = np.array(flat_out)
            if got.view(np.uint64).tolist() != want.view(np.uint64).tolist():
                i = int(np.argmax(got.view(np.uint64) != want.view(np.uint64)))
                raise SelftestError(folder, "golden",
                                    f"{kernel}: output {i}: C {got[i]!r} != CasADi {want[i]!r}")
            if flib is not None and want.size:
                # same (float-representable) inputs through both builds
                ins32 = [x.astype(np.float32).astype(float) for x in ins]
                ref = np.concatenate(lib.call(kernel, ins32, out_sizes))
                fgot = np.concatenate(flib.call(kernel, ins32, out_sizes)).astype(float)
                scale = max(scale, float(np.max(np.abs(ref))))
                err = max(err, float(np.max(np.abs(fgot - ref))))
            vectors += 1
        rel = err / scale
        per[kernel] = rel
        worst_rel = max(worst_rel, rel)
    return {"vectors": vectors, "kernels": len(per), "float_rel": per, "float_max_rel": worst_rel}


def check_symbols(folder: Path, archive: Path) -> dict:
    """Defined globals carry the prefix; nothing forbidden; undefined only libm."""
    system = system_of(folder)
    text = _run(["nm", "-g", str(archive)], "symbols", folder)
    defined, undefined = set(), set()
    for line in text.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[1] in "TDBRCSGV":
            defined.add(parts[2])
        elif len(parts) == 2 and parts[0] == "U":
            undefined.add(parts[1])
    undefined -= defined
    bad = sorted(s for s in defined if not s.startswith(f"{system}_"))
    if bad:
        raise SelftestError(folder, "symbols", f"unprefixed globals: {bad}")
    mutable = _run(["nm", str(archive)], "symbols", folder)
    statics = [ln for ln in mutable.splitlines() if re.search(r" [bBdDC] ", ln)]
    if statics:
        raise SelftestError(folder, "symbols", f"mutable static data: {statics}")
    libm = {s[:-1] if s.endswith("f") and s[:-1] in LIBM else s for s in undefined}
    if not libm <= LIBM or any(s in FORBIDDEN for s in undefined):
        raise SelftestError(folder, "symbols", f"undefined outside libm: {sorted(undefined)}")
    return {"defined": sorted(defined), "undefined": sorted(undefined)}


def float_clean(folder: Path) -> int:
    """Count double instructions in the float build's assembly (x86-64 only; -1 elsewhere)."""
    system = system_of(folder)
    if os.uname().machine not in ("x86_64", "amd64"):
        return -1
    count = 0
    for src in (f"{system}_kernels_f32.c", f"{system}.c"):
        asm = _run([_cc(), "-std=c99", "-O0", f"-D{system.upper()}_FLOAT32", "-I", str(folder),
                    "-S", str(folder / src), "-o", "-"], "float", folder)
        count += len(re.findall(r"\b(cvtss2sd|cvtsd2ss|addsd|subsd|mulsd|divsd)\b", asm))
    return count


def selftest(folder: Path) -> dict:
    """Compile (strict, double + float), check symbols, run the examples, compare golden vectors.

    Returns:
        Figures: seconds, vectors compared (0 ULP), float max relative error, symbol counts.

    Raises:
        SelftestError: naming the stage (compile, symbols, example, golden, float).
    """
    folder = Path(folder).resolve()
    system = system_of(folder)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix=f"{system}_selftest_") as tmp:
        build = Path(tmp)
        _run(["make", "-s", "-C", str(folder), f"BUILD={build}", f"CC={_cc()}"], "compile", folder)
        examples = {}
        for exe in ("example", "example_f32"):
            examples[exe] = _run([str(build / exe)], "example", folder)
        syms = check_symbols(folder, build / f"lib{system}.a")
        fsyms = check_symbols(folder, build / f"lib{system}_f32.a")
        doubles = float_clean(folder)
        if doubles > 0:
            raise SelftestError(folder, "float", f"{doubles} double instructions in float build")
        lib = KernelLib(shared_object(folder, build / "k64.so", False), False)
        flib = KernelLib(shared_object(folder, build / "k32.so", True), True)
        b2b = back_to_back(folder, lib, flib)
        if b2b["float_max_rel"] > FLOAT_RTOL:
            raise SelftestError(folder, "float", f"float vs double {b2b['float_rel']}")
    return {
        "system": system,
        "seconds": round(time.perf_counter() - t0, 2),
        "golden_vectors": b2b["vectors"],
        "kernels": b2b["kernels"],
        "max_ulp": 0,
        "float_max_rel": b2b["float_max_rel"],
        "float_rel": b2b["float_rel"],
        "exported": len(syms["defined"]),
        "undefined": syms["undefined"],
        "undefined_f32": fsyms["undefined"],
        "double_ops_in_float_build": doubles,
        "example": examples["example"],
    }
