"""Portable evaluation of a CasADi SX Function: the same bits on every IEEE 754 host.

CasADi's own evaluation (its virtual machine) and the generated C call the host's libm for
``sin``, ``exp``, ``pow``...; glibc picks a different implementation of those by CPU feature
(FMA, AVX2, AVX-512) and other C libraries have their own, so their last bits are not portable.
Committed golden outputs are therefore computed here instead, by walking the Function's
algorithm (``instruction_id`` ...) over arrays of vectors:

- the operations IEEE 754 requires to be correctly rounded (``+ - * /``, ``sqrt``, comparisons,
  ``fabs``, ``floor``, ``fmod``, ``copysign``...) run as single NumPy float64 operations, one
  per instruction, in the algorithm's order (NumPy's element-wise arithmetic is IEEE 754 on
  every CPU path; nothing is fused), so their bits equal the C's and CasADi's on any host;
- every other elementary function (:data:`LIBM_OPS`) is **correctly rounded**: evaluated with
  mpmath at :data:`PRECISION` bits (pure integer arithmetic) and rounded to the nearest double.

A kernel whose algorithm has no :data:`LIBM_OPS` instruction (:func:`libm_calls` is empty, the
paper's spacecraft) therefore has golden outputs equal bit for bit to the C built on any host;
one with ``sin``/``cos`` (an arm) has outputs that are the correctly rounded reference, which a
host libm matches except in the last bits of rare arguments (the self-test then compares the C
with CasADi on the same machine at 0 ULP and with this reference within a tolerance; see
:mod:`derive.codegen.selftest`).

>>> import casadi as ca
>>> x = ca.SX.sym("x"); f = ca.Function("f", [x], [ca.sqrt(x) * 3 + 1])
>>> [float(v) for v in evaluate(f, [np.array([[2.0], [9.0]])])[0][:, 0]]
[5.242640687119286, 10.0]
>>> libm_calls(f), libm_calls(ca.Function("g", [x], [ca.sin(x)]))
((), ('sin',))
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import casadi as ca
import mpmath
import numpy as np

from .errors import CodegenError

PRECISION = 256  # bits of the mpmath evaluation before the one rounding to double

Array = np.ndarray

# Correctly rounded by IEEE 754 (or exact): one NumPy operation each, the C's own expression.
_EXACT1: dict[int, Callable[[Array], Array]] = {
    ca.OP_ASSIGN: lambda x: x,
    ca.OP_NEG: np.negative,
    ca.OP_SQRT: np.sqrt,
    ca.OP_SQ: lambda x: x * x,
    ca.OP_TWICE: lambda x: x + x,
    ca.OP_INV: lambda x: 1.0 / x,
    # casadi_fabs is ``x>0 ? x : -x`` in the generated C
    ca.OP_FABS: lambda x: np.where(x > 0, x, -x),
    ca.OP_FLOOR: np.floor,
    ca.OP_CEIL: np.ceil,
    ca.OP_NOT: lambda x: (x == 0).astype(float),
    ca.OP_SIGN: lambda x: np.where(x < 0, -1.0, np.where(x > 0, 1.0, x)),
}
_EXACT2: dict[int, Callable[[Array, Array], Array]] = {
    ca.OP_ADD: np.add,
    ca.OP_SUB: np.subtract,
    ca.OP_MUL: np.multiply,
    ca.OP_DIV: np.divide,
    ca.OP_LT: lambda x, y: (x < y).astype(float),
    ca.OP_LE: lambda x, y: (x <= y).astype(float),
    ca.OP_EQ: lambda x, y: (x == y).astype(float),
    ca.OP_NE: lambda x, y: (x != y).astype(float),
    ca.OP_AND: lambda x, y: ((x != 0) & (y != 0)).astype(float),
    ca.OP_OR: lambda x, y: ((x != 0) | (y != 0)).astype(float),
    ca.OP_IF_ELSE_ZERO: lambda x, y: np.where(x != 0, y, 0.0),
    # the generated helpers (derive.codegen.emit.MAXMIN): a NaN operand gives the other one
    ca.OP_FMAX: lambda x, y: np.where((x >= y) | (y != y), x, y),
    ca.OP_FMIN: lambda x, y: np.where((x <= y) | (y != y), x, y),
    ca.OP_FMOD: np.fmod,
    ca.OP_COPYSIGN: np.copysign,
}

# Elementary functions whose last bits depend on the libm: name (as in C) -> mpmath function.
_MP1: dict[int, tuple[str, Callable]] = {
    ca.OP_SIN: ("sin", mpmath.sin), ca.OP_COS: ("cos", mpmath.cos),
    ca.OP_TAN: ("tan", mpmath.tan), ca.OP_ASIN: ("asin", mpmath.asin),
    ca.OP_ACOS: ("acos", mpmath.acos), ca.OP_ATAN: ("atan", mpmath.atan),
    ca.OP_SINH: ("sinh", mpmath.sinh), ca.OP_COSH: ("cosh", mpmath.cosh),
    ca.OP_TANH: ("tanh", mpmath.tanh), ca.OP_ASINH: ("asinh", mpmath.asinh),
    ca.OP_ACOSH: ("acosh", mpmath.acosh), ca.OP_ATANH: ("atanh", mpmath.atanh),
    ca.OP_EXP: ("exp", mpmath.exp), ca.OP_LOG: ("log", mpmath.log),
    ca.OP_EXPM1: ("expm1", mpmath.expm1), ca.OP_LOG1P: ("log1p", mpmath.log1p),
    ca.OP_ERF: ("erf", mpmath.erf),
}
_MP2: dict[int, tuple[str, Callable | None]] = {
    ca.OP_POW: ("pow", None), ca.OP_CONSTPOW: ("pow", None),
    ca.OP_ATAN2: ("atan2", mpmath.atan2), ca.OP_HYPOT: ("hypot", mpmath.hypot),
}
LIBM_OPS = frozenset(_MP1) | frozenset(_MP2)
# odd functions: f(+-0) = +-0 (mpmath has no signed zero)
_ODD = {"sin", "tan", "asin", "atan", "sinh", "tanh", "asinh", "atanh", "expm1", "log1p", "erf"}
_IO = {ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST}


def _to_double(v: mpmath.mpf) -> float:
    """``v`` rounded to the nearest double (ties to even), subnormals and overflow included."""
    if not mpmath.isfinite(v):
        return float(v)
    if v == 0:
        return 0.0
    _, e = mpmath.frexp(v)  # v = m 2^e, 1/2 <= |m| < 1
    k = 53 - int(e) if e > -1021 else 1074  # scale to the integer significand
    n = int(mpmath.nint(mpmath.ldexp(v, k)))  # exact scaling, then round half to even
    try:
        return math.ldexp(n, -k)
    except OverflowError:
        return math.copysign(math.inf, n)


def _pow(x: float, y: float) -> float:
    """C99 pow (Annex F special cases), correctly rounded."""
    if y == 0 or x == 1:
        return 1.0
    if math.isnan(x) or math.isnan(y):
        return math.nan
    integral = math.isfinite(y) and y == math.floor(y)
    odd = integral and abs(y) < 2.0**53 and int(y) % 2 == 1
    if x == 0:
        sign = math.copysign(1.0, x) if odd else 1.0
        return math.copysign(0.0, sign) if y > 0 else math.copysign(math.inf, sign)
    if math.isinf(x) or math.isinf(y):
        return math.pow(x, y)  # exact special values (0, inf, 1), identical in every libm
    if x < 0 and not integral:
        return math.nan
    r = mpmath.power(mpmath.mpf(abs(x)), mpmath.mpf(y))
    out = _to_double(r)
    return -out if x < 0 and odd else out


def _unary(name: str, fn: Callable, x: float) -> float:
    if math.isnan(x):
        return math.nan
    if x == 0 and name in _ODD:
        return x
    if math.isinf(x):
        return math.nan if name in {"sin", "cos", "tan"} else float(fn(mpmath.mpf(x)))
    try:
        v = fn(mpmath.mpf(x))
    except (ValueError, ZeroDivisionError):
        return math.nan
    if isinstance(v, mpmath.mpc):  # outside the real domain (asin(2), log(-1), ...)
        return math.nan if v.imag != 0 else _to_double(v.real)
    return _to_double(v)


def _binary(name: str, fn: Callable | None, x: float, y: float) -> float:
    if name == "pow":
        return _pow(x, y)
    if math.isnan(x) or math.isnan(y):
        return math.nan
    if name == "atan2" and (x == 0 or math.isinf(x) or math.isinf(y)):
        return math.atan2(x, y)  # special values: +-0, or a multiple of pi/4 rounded once
    if name == "hypot" and (math.isinf(x) or math.isinf(y)):
        return math.inf
    assert fn is not None  # only pow has no mpmath function, handled above
    return _to_double(fn(mpmath.mpf(x), mpmath.mpf(y)))


def _elementwise(op: Callable, *args: Array) -> Array:
    with mpmath.workprec(PRECISION):
        flat = [a.ravel() for a in args]
        return np.array([op(*(float(a[k]) for a in flat)) for k in range(flat[0].size)],
                        dtype=float).reshape(args[0].shape)


def libm_calls(f: ca.Function) -> tuple[str, ...]:
    """The libm-dependent elementary functions ``f``'s algorithm calls (sorted C names)."""
    names = set()
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        if op in _MP1:
            names.add(_MP1[op][0])
        elif op in _MP2:
            names.add(_MP2[op][0])
    return tuple(sorted(names))


def evaluate(f: ca.Function, inputs: Sequence[Array]) -> list[Array]:
    """The outputs of ``f`` for a batch of vectors, portably (module docstring).

    Args:
        inputs: one array per input of ``f``, shape (vectors, dense size), column-major.

    Returns:
        One array per output, shape (vectors, dense size), column-major (structural zeros 0).

    Raises:
        CodegenError: an instruction this evaluator does not know (named).
    """
    count = int(np.asarray(inputs[0]).shape[0]) if len(inputs) else 1
    dense_in = [np.asarray(x, dtype=float).reshape(count, -1) for x in inputs]
    outs = [np.zeros((count, f.numel_out(i))) for i in range(f.n_out())]
    pos_in = [_dense_positions(f.sparsity_in(i)) for i in range(f.n_in())]
    pos_out = [_dense_positions(f.sparsity_out(i)) for i in range(f.n_out())]
    work: dict[int, Array] = {}
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        a = f.instruction_input(k)
        r = f.instruction_output(k)
        if op == ca.OP_INPUT:
            work[r[0]] = dense_in[a[0]][:, pos_in[a[0]][a[1]]].copy()
        elif op == ca.OP_OUTPUT:
            outs[r[0]][:, pos_out[r[0]][r[1]]] = work[a[0]]
        elif op == ca.OP_CONST:
            work[r[0]] = np.full(count, float(f.instruction_constant(k)))
        elif op in _EXACT1:
            work[r[0]] = _EXACT1[op](work[a[0]])
        elif op in _EXACT2:
            work[r[0]] = _EXACT2[op](work[a[0]], work[a[1]])
        elif op in _MP1:
            name, fn = _MP1[op]
            work[r[0]] = _elementwise(lambda x, n=name, g=fn: _unary(n, g, x), work[a[0]])
        elif op in _MP2:
            name, fn2 = _MP2[op]
            work[r[0]] = _elementwise(lambda x, y, n=name, g=fn2: _binary(n, g, x, y),
                                      work[a[0]], work[a[1]])
        else:
            raise CodegenError(f"{f.name()}: instruction {k} (CasADi operation {op}) has no "
                               "portable evaluation (derive.codegen.reference)")
    return outs


def evaluate_one(f: ca.Function, inputs: Sequence[Array]) -> list[Array]:
    """:func:`evaluate` of one vector: flat column-major inputs -> flat outputs."""
    batch = [np.asarray(x, dtype=float).reshape(1, -1) for x in inputs]
    return [y[0] for y in evaluate(f, batch)]


def _dense_positions(sp: ca.Sparsity) -> list[int]:
    """Column-major dense index of each structural non-zero."""
    rows, cols = sp.get_triplet()
    return [c * sp.size1() + r for r, c in zip(rows, cols, strict=True)]
