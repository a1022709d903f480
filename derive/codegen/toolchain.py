"""The C toolchain facts, in one home: flags, the symbols generated C may use, the compiler.

Every C build of the project reads them: the generated Makefile (through the library's template
context), the self-test, the runtime build, the embedded gates, the C fuzzer, the benchmarks and
the tests. Changing a flag here changes it everywhere (and, through the Makefile, the generated
bytes: ``derive/codegen`` is an input of every manifest).
"""

from __future__ import annotations

import os
import shutil

STD = "c99"
WARNINGS = ("-Wall", "-Wextra", "-Werror", "-pedantic")
STRICT = (f"-std={STD}", *WARNINGS)
# No FMA contraction and no -ffast-math: the golden vectors are the IEEE 754 bits of each
# operation in order (docs/codegen.md), the saturation relies on IEEE fmin/fmax, the validation
# on NaN/Inf tests.
FP = ("-ffp-contract=off",)
OPT = ("-O2", *FP)
# Flags that break IEEE 754 semantics: refused by the generated Makefile and the C sources.
UNSAFE_MATH = ("-ffast-math", "-Ofast", "-ffinite-math-only", "-funsafe-math-optimizations")
# Symbols generated C may not call (no heap, no I/O, no exit).
FORBIDDEN = ("malloc", "calloc", "realloc", "free", "printf", "fprintf", "puts", "abort", "exit")
# libm functions CasADi's generated code may call (their float forms add an "f").
LIBM = ("sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "exp",
        "log", "sqrt", "pow", "fabs", "fmin", "fmax", "floor", "ceil", "copysign", "erf")
# Undefined symbols a generated library may have: LIBM, and glibc's sincos (GCC merges sin(x)
# and cos(x) of one x at -O2).
LIBM_UNDEFINED = frozenset(LIBM) | {"sincos"}
# Double-precision libm names the float build must not reference (the embedded gates: any of
# these, or a soft-float double helper, in a float build is a double operation).
LIBM_DOUBLE = (*LIBM, "cbrt", "hypot", "fmod", "exp2", "log2", "log10", "expm1", "log1p",
               "round", "trunc")


def strict(std: str = STD) -> list[str]:
    """The strict warning flags for C standard ``std`` (``c89``, ``c99``, ``gnu99``...)."""
    return [f"-std={std}", *WARNINGS]


def cc() -> str:
    """The host C compiler: ``$CC``, else gcc, else cc."""
    return os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc") or "cc"
