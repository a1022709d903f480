"""Self-test of a generated library folder: compile, symbols, example, golden back-to-back.

Needs a C compiler (``cc``/``gcc``), ``make``, ``nm`` and ``ar``; the golden files carry CasADi's
outputs. Raises :class:`SelftestError` naming the failing stage.

Float build accuracy (the float kernels against the double ones on the same float-representable
inputs), derived from each kernel's conditioning rather than from one constant:

- every kernel, every vector, every output entry y: |y_f - y_d| <= SLACK E(y), where E is the
  error bound of the kernel's own algorithm run in float at that vector
  (:mod:`derive.codegen.float_bound`: running error analysis over the CasADi instructions,
  second-order terms included; entries behind an undecided decision are not compared). E grows
  where the kernel is ill conditioned at the vector (a solve with a near-singular M, a
  cancellation) and is a few u |y| where it is not, so one rule holds every kernel to what its
  algorithm can do in float (``float_bound``: the worst |y_f - y_d| / (SLACK E), <= 1). The old
  full-scale figure max |f - d| / max |d| (``float_rel``, ``float_max_rel``) is still reported;
  it is no longer a rule (a constant 1e-5 failed well-computed ill-conditioned kernels such as
  a 3-link arm's plant and let 2e-5 errors on well-conditioned vectors through);
- in addition, the kernels of ``derive.codegen.laws.INVERTING`` (``ideal_leader``,
  ``ideal_follower``: they compute M^-1 and M_i M_j^-1): per vector and per output y,
  ``max |y_f - y_d| <= C_n kappa u max |y_d|`` with u = 2^-24 (float unit roundoff),
  kappa = max 2-norm condition number of the vector's mass matrices M(p, q) (from the double
  ``mass_matrix`` kernel; every golden vector must have them positive definite, the kernels'
  domain) and C_n = 8 n (:func:`inverse_constant`): any algorithm inverting M in float has a
  forward error of order c_n kappa u with c_n = O(n) (Higham, *Accuracy and Stability of
  Numerical Algorithms*, ch. 14). docs/embedded.md gives the measured ratios.

The kernels that factorize M (``PIVOTS``: ``mass_matrix`` and ``plant``): on the vectors where
M(p, q) is positive definite their LDL^T pivots ``piv`` (the positive-definiteness test behind
``<SYS>_E_PARAM``) also follow the C_n kappa u rule. Where M is not positive definite (golden
vectors of these two kernels are drawn off the domain too) the pivots after the first
non-positive one are meaningless by construction (``derive.codegen.laws.ldl_pivots``) and only
the bound rule applies (the double build still matches every output bit for bit).
Decision outputs (``DECISIONS``: the 0/1 convergence test of the step bound's Newton step) are
threshold tests that float rounding may flip: the bound rule compares them where the test is
decided at the vector (its operands farther from the threshold than their bounds), and they
are matched bit for bit in double.
"""

from __future__ import annotations

import ctypes
import os
import re
import subprocess
import tempfile
import time
from collections.abc import Mapping
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from .. import precision
from ..publish import checkpoint
from . import float_bound, golden, toolchain
from .errors import CodegenError, SelftestError

STRICT = list(toolchain.STRICT)
OPT = list(toolchain.OPT)
FORBIDDEN = toolchain.FORBIDDEN
LIBM = toolchain.LIBM_UNDEFINED
# Kernels calling libm-dependent functions (``# libm: sin cos`` ...): the host libm against the
# correctly rounded golden reference, at full scale (a few ulps of each call, propagated).
LIBM_RTOL = 1e-10
FLOAT_U = 2.0 ** -24  # unit roundoff of IEEE 754 single precision


def inverse_constant(n: int) -> float:
    """C_n = 8 n of the float bound of the mass-matrix-inverting kernels (n degrees of
    freedom; see the module docstring)."""
    return 8.0 * n


def _cc() -> str:
    return toolchain.cc()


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


def shared_object(folder: Path, out: Path, single: bool, extra: list[str] | None = None,
                  kernels: Path | None = None) -> Path:
    """Build wrapper + kernels (double or float) as a shared object for ctypes (``kernels``:
    another kernel source than the folder's, the double reference of a float-only library)."""
    system = system_of(folder)
    build = "float" if single else "double"
    kern = kernels if kernels is not None else folder / precision.kernels_file(system, build)
    flags = STRICT + OPT + ["-fPIC", "-shared"] + (extra or []) + precision.defines(system, build)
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


def condition(lib: KernelLib, system: str, named: dict[str, np.ndarray],
              pairs: tuple[tuple[str, str], ...], where: str) -> float:
    """max 2-norm condition number of the mass matrices M(p, q) of ``pairs`` (input names),
    evaluated by the ``mass_matrix`` kernel of ``lib``.

    Raises:
        SelftestError: an M is not positive definite (an LDL^T pivot is not > 0): the vector
            is outside the inverting kernels' domain.
    """
    kappa = 1.0
    for pname, qname in pairs:
        n = named[qname].size
        M, piv = lib.call(f"{system}_kernel_mass_matrix", [named[pname], named[qname]],
                          [n * n, n])
        if not np.all(piv > 0):
            raise SelftestError(where, "golden", f"M({pname}, {qname}) is not positive "
                                "definite: the vector is outside the kernel's domain")
        kappa = max(kappa, float(np.linalg.cond(M.reshape(n, n, order="F"))))
    return kappa


def kappa_ratio(ref: list[np.ndarray], got: list[np.ndarray], kappa: float) -> float:
    """max over outputs y of max |y_f - y_d| / (kappa u max |y_d|) (0 for exact outputs, inf
    for a non-zero error on an all-zero output)."""
    worst = 0.0
    for d, f in zip(ref, got, strict=True):
        if not d.size:
            continue
        err, scale = float(np.max(np.abs(f - d))), float(np.max(np.abs(d)))
        worst = max(worst, err / (kappa * FLOAT_U * scale) if scale > 0 else
                    (0.0 if err == 0 else float("inf")))
    return worst


def _split(flat: list[float], sizes: list[int]) -> list[np.ndarray]:
    out, k = [], 0
    for s in sizes:
        out.append(np.array(flat[k:k + s]))
        k += s
    return out


PIVOTS = {"mass_matrix": ("p", "q"), "plant": ("p", "q")}  # kernel -> its M(p, q) inputs
# Decisions (0/1 outputs): a threshold test that float rounding may flip; bit for bit in double,
# not compared in float (the step bound's convergence test: its float loop is checked end to end
# by the PIL, host against target).
DECISIONS = {"bound_newton": "done"}


def _bits_differ(got: np.ndarray, want: np.ndarray) -> int | None:
    """The first output index whose bits differ, or None."""
    g, w = got.view(np.uint64), want.view(np.uint64)
    return None if np.array_equal(g, w) else int(np.argmax(g != w))


def back_to_back(folder: Path, lib: KernelLib, flib: KernelLib | None = None,
                 casadi: Mapping[str, Any] | None = None) -> dict:
    """Compare every golden file with the C kernels.

    Double: a kernel calling no libm-dependent function (``# libm: none``) must give the
    golden bits (0 ULP, on any host: both follow IEEE 754 operation by operation); one calling
    ``sin``... (the golden outputs are the correctly rounded reference) must stay within
    :data:`LIBM_RTOL` of them at full scale (``libm_rel``), and with ``casadi`` (kernel name ->
    CasADi Function, the pipeline's own) every kernel must also give CasADi's bits on this
    machine (0 ULP, same libm). Float build vs double build on the float-rounded inputs: the
    rules of the module docstring: ``float_rel`` is max |f - d| / max |d| over all of a
    kernel's vectors and outputs but the pivots of PIVOTS (every kernel; checked for those not
    in INVERTING, whose maximum is ``float_max_rel``), ``float_kappa`` the worst
    :func:`kappa_ratio` of each inverting kernel and ``float_pivot_kappa`` that of the pivots
    of each PIVOTS kernel on its positive-definite vectors (its other outputs: ``float_rel``
    with each vector's error over kappa) (both checked against
    :func:`inverse_constant`)."""
    from .laws import INVERTING

    system = system_of(folder)
    if flib is not None and casadi is None:
        raise SelftestError(folder, "float", "the float rules need the kernels' CasADi "
                            "Functions (their error bounds come from the algorithm)")
    vectors, worst_rel = 0, 0.0
    per: dict[str, float] = {}
    bounds: dict[str, float] = {}
    kappas: dict[str, float] = {}
    pivots: dict[str, float] = {}
    libm_rel: dict[str, float] = {}
    for path in sorted((folder / "golden").glob("*.txt")):
        try:
            g = golden.parse(path)
        except CodegenError as bad:
            raise SelftestError(folder, "golden", str(bad)) from None
        kernel = g.kernel
        in_layout = list(g.inputs)
        in_sizes, out_sizes = [k for _, k in in_layout], [k for _, k in g.outputs]
        entry = kernel.removeprefix(f"{system}_kernel_")
        pairs = INVERTING.get(entry)
        out_names = [nm for nm, _ in g.outputs]
        piv_at = out_names.index("piv") if entry in PIVOTS and "piv" in out_names else None
        vm = casadi.get(kernel) if casadi is not None else None
        err, scale = 0.0, 1e-30
        lerr, lscale = 0.0, 0.0
        rows32: list[list[np.ndarray]] = []  # the float-representable inputs of each vector
        E: list[np.ndarray] = []
        if flib is not None and out_sizes:
            if vm is None:
                raise SelftestError(folder, "float", f"{kernel}: no CasADi Function for its "
                                    "error bound")
            rows32 = [[x.astype(np.float32).astype(float) for x in _split(fi, in_sizes)]
                      for fi, _ in g.rows]
            E = float_bound.bound(vm, [np.stack([r[i] for r in rows32])
                                       for i in range(len(in_sizes))])
            bounds[kernel] = 0.0
        for row, (flat_in, flat_out) in enumerate(g.rows):
            ins = _split(flat_in, in_sizes)
            got = np.concatenate(lib.call(kernel, ins, out_sizes)) if out_sizes else \
                np.zeros(0)
            want = np.array(flat_out)
            if not g.libm:
                i = _bits_differ(got, want)
                if i is not None:
                    raise SelftestError(folder, "golden", f"{kernel}: output {i}: C "
                                        f"{got[i]!r} != reference {want[i]!r}")
            else:
                lerr = max(lerr, float(np.max(np.abs(got - want), initial=0.0)))
                lscale = max(lscale, float(np.max(np.abs(want), initial=0.0)))
            if vm is not None:
                here = np.concatenate(golden.evaluate(vm, ins)) if out_sizes else np.zeros(0)
                i = _bits_differ(got, here)
                if i is not None:
                    raise SelftestError(folder, "golden", f"{kernel}: output {i}: C "
                                        f"{got[i]!r} != CasADi {here[i]!r} on this machine")
            if flib is not None and want.size:
                ins32 = rows32[row]  # the same inputs through both builds
                refs = lib.call(kernel, ins32, out_sizes)
                fgots = [y.astype(float) for y in flib.call(kernel, ins32, out_sizes)]
                bounds[kernel] = max(bounds[kernel], bound_ratio(
                    refs, fgots, [e[row] for e in E]))
                solve = 1.0  # the kappa of the M a PIVOTS kernel factorizes (and solves with)
                if piv_at is not None:
                    if not np.all(refs[piv_at] > 0):  # M(p, q) not positive definite
                        vectors += 1
                        continue
                    named = {nm: x for (nm, _), x in zip(in_layout, ins32, strict=True)}
                    solve = condition(lib, system, named, (PIVOTS[entry],), path.name)
                    pivots[kernel] = max(pivots.get(kernel, 0.0), kappa_ratio(
                        [refs[piv_at]], [fgots[piv_at]], solve))
                    refs = refs[:piv_at] + refs[piv_at + 1:]
                    fgots = fgots[:piv_at] + fgots[piv_at + 1:]
                if entry in DECISIONS:
                    at = out_names.index(DECISIONS[entry])
                    refs, fgots = refs[:at] + refs[at + 1:], fgots[:at] + fgots[at + 1:]
                ref, fgot = np.concatenate(refs), np.concatenate(fgots)
                scale = max(scale, float(np.max(np.abs(ref))))
                err = max(err, float(np.max(np.abs(fgot - ref))) / solve)
                if pairs:
                    named = {nm: x for (nm, _), x in zip(in_layout, ins32, strict=True)}
                    kappa = condition(lib, system, named, pairs, f"{path.name}: vector "
                                      f"{vectors}")
                    kappas[kernel] = max(kappas.get(kernel, 0.0),
                                         kappa_ratio(refs, fgots, kappa))
            vectors += 1
        if g.libm:
            libm_rel[kernel] = lerr / lscale if lscale > 0 else (0.0 if lerr == 0 else np.inf)
            if not libm_rel[kernel] <= LIBM_RTOL:
                raise SelftestError(folder, "golden", f"{kernel} (calls {', '.join(g.libm)}): "
                                    f"C differs from the correctly rounded reference by "
                                    f"{libm_rel[kernel]:.3g} > {LIBM_RTOL:g} at full scale")
        rel = err / scale
        per[kernel] = rel
        if not pairs:
            worst_rel = max(worst_rel, rel)
    return {"vectors": vectors, "kernels": len(per), "float_rel": per, "float_max_rel": worst_rel,
            "float_bound": bounds, "float_kappa": kappas, "float_pivot_kappa": pivots,
            "libm_rel": libm_rel, "casadi_checked": casadi is not None}


def bound_ratio(ref: list[np.ndarray], got: list[np.ndarray], E: list[np.ndarray]) -> float:
    """max over the entries of |got - ref| / (SLACK E) (:mod:`derive.codegen.float_bound`),
    over the entries whose bound is finite (``inf``: an undecided decision on the way); a
    non-zero error where E = 0 (an exact result) is ``inf``."""
    worst = 0.0
    for d, f, e in zip(ref, got, E, strict=True):
        keep = np.isfinite(e) & np.isfinite(d)
        diff = np.abs(f[keep] - d[keep])
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(diff == 0, 0.0, diff / (float_bound.SLACK * e[keep]))
        worst = max(worst, float(np.max(r, initial=0.0)))
    return worst


def float_failures(b2b: dict, n: int) -> list[str]:
    """The float rules of the module docstring that ``back_to_back``'s figures break."""
    out = [f"{k}: error {v:.3g} x its bound ({float_bound.SLACK:g} E, derived from the "
           "kernel's algorithm at each vector)" for k, v in b2b["float_bound"].items()
           if not v <= 1.0]
    c = inverse_constant(n)
    out += [f"{k}: error {v:.3g} kappa u |y| > C_n = {c:g} kappa u |y|"
            for k, v in b2b["float_kappa"].items() if not v <= c]
    out += [f"{k}: pivots: error {v:.3g} kappa u |piv| > C_n = {c:g} kappa u |piv|"
            for k, v in b2b.get("float_pivot_kappa", {}).items() if not v <= c]
    return out


def _nq(folder: Path, system: str) -> int:
    """n (``<SYS>_NQ`` of the wrapper header)."""
    m = re.search(rf"#define {system.upper()}_NQ (\d+)", (folder / f"{system}.h").read_text())
    if m is None:
        raise SelftestError(folder, "layout", f"no {system.upper()}_NQ in {system}.h")
    return int(m.group(1))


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


def builds_of(folder: Path) -> tuple[str, ...]:
    """The builds the library in ``folder`` ships (its ``layout.json``)."""
    import json

    try:
        doc = json.loads((Path(folder) / "layout.json").read_text())
    except (OSError, ValueError) as err:
        raise SelftestError(folder, "layout", f"layout.json: {err}") from None
    try:
        return precision.of_layout(doc)
    except CodegenError as err:
        raise SelftestError(folder, "layout", str(err)) from None


def selftest(folder: Path, casadi: Mapping[str, Any] | None = None,
             keep: Path | None = None, reference: str | None = None) -> dict:
    """Compile (strict, each shipped build), check symbols, run the examples, compare golden
    vectors.

    Args:
        casadi: kernel name -> CasADi Function (the generator's own): every kernel is then also
            compared with CasADi's evaluation on this machine, bit for bit (not committed).
        keep: a folder to keep the double and float shared objects in (``k64.so``,
            ``k32.so``: tests load them instead of compiling the kernels again).
        reference: the double kernels' source of a float-only library (``--precision float``:
            :attr:`derive.codegen.Library.reference`); the golden and float comparisons run
            against it, built in the self-test's temporary folder.

    Returns:
        Figures: seconds, vectors compared (0 ULP against the golden outputs of every kernel
        calling no libm-dependent function; ``libm_rel`` for the others), float max relative
        error (absent for a double-only library), symbol counts, the builds checked.

    Raises:
        SelftestError: naming the stage (compile, symbols, example, golden, float).
    """
    folder = Path(folder).resolve()
    system = system_of(folder)
    builds = builds_of(folder)
    single = "float" in builds
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix=f"{system}_selftest_") as tmp:
        build = Path(tmp)
        jobs = f"-j{min(4, os.cpu_count() or 1)}"  # the double and float objects in parallel
        _run(["make", "-s", jobs, "-C", str(folder), f"BUILD={build}", f"CC={_cc()}"], "compile",
             folder)
        checkpoint.reached("selftest:compiled")
        examples = {b: _run([str(build / precision.stem("example", b))], "example", folder)
                    for b in builds}
        checkpoint.reached("selftest:examples")
        syms = {b: check_symbols(folder, build / precision.archive(system, b)) for b in builds}
        doubles = float_clean(folder) if single else 0
        if doubles > 0:
            raise SelftestError(folder, "float", f"{doubles} double instructions in float build")
        kernels = None
        if "double" not in builds:
            if reference is None:
                raise SelftestError(folder, "golden", "a float-only library needs the double "
                                    "kernels' source as the reference")
            kernels = build / "reference" / precision.kernels_file(system, "double")
            kernels.parent.mkdir()
            kernels.write_text(reference)
        out = Path(keep) if keep is not None else build
        with ThreadPoolExecutor(max_workers=2) as pool:  # two compilers at once
            objs = list(pool.map(lambda one: shared_object(
                folder, out / f"k{32 if one else 64}.so", one,
                kernels=None if one else kernels), (False, True) if single else (False,)))
        lib = KernelLib(objs[0], False)
        flib = KernelLib(objs[1], True) if single else None
        checkpoint.reached("selftest:golden")
        b2b = back_to_back(folder, lib, flib, casadi)
        bad = float_failures(b2b, _nq(folder, system)) if single else []
        if bad:
            raise SelftestError(folder, "float", "float vs double: " + "; ".join(bad) +
                                " (a double-only library: --precision double)")
    first = builds[0]
    figures = {
        "system": system,
        "builds": list(builds),
        "seconds": round(time.perf_counter() - t0, 2),
        "golden_vectors": b2b["vectors"],
        "kernels": b2b["kernels"],
        "max_ulp": 0,
        "libm_rel": b2b["libm_rel"],
        "casadi_0ulp_here": b2b["casadi_checked"],
        "exported": len(syms[first]["defined"]),
        "example": examples[first],
    }
    if "double" in builds:
        figures["undefined"] = syms["double"]["undefined"]
    if single:
        figures.update({
            "float_max_rel": b2b["float_max_rel"],
            "float_bound": b2b["float_bound"],
            "float_bound_max": max(b2b["float_bound"].values(), default=0.0),
            "float_rel": b2b["float_rel"],
            "float_kappa": b2b["float_kappa"],
            "float_pivot_kappa": b2b["float_pivot_kappa"],
            "float_kappa_bound": inverse_constant(_nq(folder, system)),
            "undefined_f32": syms["float"]["undefined"],
            "double_ops_in_float_build": doubles,
        })
    return figures
