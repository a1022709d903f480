"""Code generation (issue 3): CasADi kernels and a flight-style C library per system.

Entry points (the pipeline wires them):

- :func:`generate` writes ``<system>_kernels.c/.h`` (double), ``<system>_kernels_f32.c`` (float;
  the builds of the user's ``--precision``, :mod:`derive.precision`), the wrapper
  ``<system>.h/.c``, ``Makefile``, ``example.c``, ``golden/*.txt`` and ``layout.json`` (the
  estimate layout for the runtime, :mod:`derive.codegen.layout`) into a folder.
- :func:`derive.codegen.selftest.selftest` compiles them (strict flags, each build), checks
  the symbols, runs the example and compares the C kernels with the golden vectors bit for bit.
"""

from __future__ import annotations

import decimal
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import mpmath
import numpy as np
import sympy as sp

from .. import precision
from ..derivation import Derivation
from ..errors import ChecksFailedError
from ..publish.provenance import banner
from ..regressors.structure import STRUCTURES
from . import emit, golden, layout, library, reference
from .errors import CodegenError, SelftestError
from .laws import INVERTING, Laws, build, newton_step
from .selftest import selftest  # the function shadows the submodule name on purpose
from .stability import EPS_DOUBLE, NEWTON_STEPS

__all__ = ["generate", "emit_library", "Library", "selftest", "build", "Laws", "CodegenError",
           "SelftestError"]


def _banner(producer: str, style: str = "c") -> str:
    if style == "c":
        return banner(producer, comment=("/*", "*/"))
    return banner(producer, comment=("#", "")).rstrip()


def _override_note(override: list[str], style: str = "c") -> str:
    if not override:
        return ""
    names = ", ".join(override)
    return (f"\n/* Override: required checks that did not hold: {names} */" if style == "c"
            else f"\n# Override: required checks that did not hold: {names}")


EXAMPLE_DT = 1e-4  # s, the example's control period unless its leader step bound is smaller


def _floor_digits(x: float, keep: int) -> float:
    """``x`` > 0 rounded down to ``keep`` significant decimal digits, exactly (``decimal``; the
    result is the double nearest that decimal, as ``float(str)``), the same on every host."""
    with decimal.localcontext() as ctx:
        ctx.prec = 1100  # a double's exact decimal expansion has at most 767 digits
        d = decimal.Decimal(x)
        quantum = decimal.Decimal(1).scaleb(d.adjusted() - keep + 1)
        return float(d.quantize(quantum, rounding=decimal.ROUND_FLOOR))


def _leader_dt_max(laws: Laws, m_min: float) -> float:
    """The forward-Euler bound of the example's leader step (the inputs of example.c: q = qd =
    0.1, r = 0, zero estimates, full mask, the paper's gains), by the portable evaluation of
    the CasADi Functions (:mod:`derive.codegen.reference`)."""
    f = laws.functions["leader_control_rates"]
    vals = {"q": 0.1, "qd": 0.1, "k_p": 50.0, "k_v": 10.0, "Q": 10.0, "S": 10.0,
            "Lambda": 1.0, "tau_max": 1.0, "delta": 0.1, "mu": 1.0}  # filled entrywise
    args = [np.full(f.nnz_in(i), 1.0 if name.startswith("mask_") else vals.get(name, 0.0))
            for i, name in enumerate(f.name_in())]
    out = dict(zip(f.name_out(), reference.evaluate_one(f, args), strict=True))
    w2, dtau2 = float(out["w2"][0]), float(out["dtau2"][0])
    start = laws.functions["bound_start"]
    svals = {"k_p": 50.0, "k_v": 10.0, "Q": 10.0, "S": 10.0, "Lambda": 1.0,
             "m_min": m_min, "m_k": 1.0, "w2": w2, "dtau2": dtau2, "eps": EPS_DOUBLE}
    b = reference.evaluate_one(start, [np.full(start.nnz_in(i), svals[name])
                                       for i, name in enumerate(start.name_in())])[0]
    for _ in range(NEWTON_STEPS):
        b = newton_step(laws.functions["bound_newton"], b)
    return float(reference.evaluate_one(laws.functions["bound_finish"], [b])[0][0])


def _smallest_eigenvalue(M: sp.MatrixBase) -> float:
    """The smallest eigenvalue of the symmetric numeric SymPy matrix ``M`` (mpmath at 50
    digits: no LAPACK, whose kernels differ by CPU)."""
    with mpmath.workdps(50):
        A = mpmath.matrix([[mpmath.mpf(str(sp.N(M[i, j], 60))) for j in range(M.cols)]
                           for i in range(M.rows)])
        return float(min(mpmath.eigsy(A, eigvals_only=True)))


def _example_values(der: Derivation, laws: Laws) -> dict:
    """m_min = smallest eigenvalue of M at the nominal parameters and q = 0 (2 digits, floor);
    dt = EXAMPLE_DT, or half the example leader step's bound (1 digit, floor) when that bound
    is below EXAMPLE_DT (the 2-link arm: 4.9e-5 s)."""
    subs = {**der.spec.nominal, **{s: 0 for s in der.spec.q}}
    m_min = _floor_digits(_smallest_eigenvalue(der.dynamics.M.xreplace(subs)), 2)
    bound = _leader_dt_max(laws, m_min)
    dt = "1e-4" if bound >= EXAMPLE_DT else repr(_floor_digits(bound / 2, 1))
    return {"dt": dt, "m_min": repr(m_min)}


@dataclass(frozen=True)
class Library:
    """What :func:`emit_library` wrote: the files (sorted), the CasADi Function of every
    kernel by its C name (for the self-test's same-machine comparison) and, for a float-only
    library, the double kernels' source the self-test compares against (not in the tree)."""

    files: list[Path]
    kernels: dict[str, ca.Function]
    reference: str | None = None


def generate(der: Derivation, folder: Path, override: list[str],
             choice: str = precision.DEFAULT) -> list[Path]:
    """The files :func:`emit_library` writes (see there)."""
    return emit_library(der, folder, override, choice).files


def emit_library(der: Derivation, folder: Path, override: list[str],
                 choice: str = precision.DEFAULT) -> Library:
    """Write the C library of ``der``'s system into ``folder`` (a fresh staging directory).

    Args:
        der: the derivation (only it is used).
        folder: output directory (created if missing).
        override: failed required checks the user allowed; recorded in every file's banner.
        choice: the builds to ship (:data:`derive.precision.PRECISIONS`).

    Returns:
        The written files, sorted.

    Raises:
        ChecksFailedError: a required check fails and is not in ``override``.
        CodegenError: a regressor needed by the laws does not exist.
    """
    missing = [c for c in der.failed() if c not in override]
    if missing:
        raise ChecksFailedError(der.spec.name, missing)
    folder = Path(folder)
    (folder / "golden").mkdir(parents=True, exist_ok=True)
    laws = build(der)
    system = laws.system
    functions = list(laws.functions.values())
    names = [f.name() for f in functions]
    src, hdr = emit.raw(functions, system)
    kb = _banner("derive.codegen.emit: CasADi CodeGenerator, flight-style post-processing")
    kb += _override_note(override)
    builds = precision.variants(choice)
    files = {precision.kernels_file(system, b): emit.source(src, names, system, kb,
                                                            single=b == "float")
             for b in builds}
    files[f"{system}_kernels.h"] = emit.header(hdr, names, system, kb, builds)
    spec = der.spec
    # Structures whose required checks do not all hold (the default one only under the
    # override): layout.json and the header say so; the runtime refuses them unless opted in.
    unproved = {s: der.failed(structure=s) for s in STRUCTURES}
    unproved = {s: names for s, names in unproved.items() if names}
    info = {"description": spec.description, "unproved": unproved,
            "q_names": ", ".join(s.name for s in spec.q),
            "qd_names": ", ".join(s.name for s in spec.qd),
            "param_names": ", ".join(s.name for s in spec.parameters),
            "example": _example_values(der, laws)}
    for template, out, style in (("system.h", f"{system}.h", "c"), ("system.c", f"{system}.c", "c"),
                                 ("example.c", "example.c", "c"),
                                 ("Makefile.mk", "Makefile", "make")):
        b = _banner(f"templates/{template}.jinja via derive.codegen.library", style)
        b += _override_note(override, style)
        ctx = library.context(laws, info, b, override, builds)
        files[out] = library.render(template, ctx)
    lb = _banner("derive.codegen.layout", "make").lstrip("# ") + _override_note(override, "make")
    files["layout.json"] = layout.text(laws, spec, lb.replace("\n# ", " "), unproved, builds)
    gb = _banner("derive.codegen.golden", "make") + _override_note(override, "make")
    for entry, f in laws.functions.items():
        pairs = INVERTING.get(entry)
        domain = (laws.functions["mass_matrix"], pairs) if pairs else None
        files[f"golden/{entry}.txt"] = golden.text(f, gb, domain=domain)
    written = []
    for rel, content in sorted(files.items()):
        path = folder / rel
        path.write_text(content)
        written.append(path)
    reference = None
    if "double" not in builds:  # the self-test's double reference, outside the tree
        reference = emit.source(src, names, system, kb, single=False)
    return Library(written, {f.name(): f for f in functions}, reference)

