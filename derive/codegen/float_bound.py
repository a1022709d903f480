"""The float build's error bound of each kernel output, derived from the kernel's own algorithm.

A float kernel is the double kernel's algorithm operation by operation in single precision
(:func:`derive.codegen.emit.to_float`; ``-ffp-contract=off``, nothing fused). Evaluated on
float-representable inputs, each operation's result carries the propagated error of its operands
plus one rounding (Higham, *Accuracy and Stability of Numerical Algorithms*, 2nd ed., section 3.3,
running error analysis). This module walks the CasADi algorithm over a batch of vectors in double
and returns, for every output entry of every vector, a bound ``E`` of |float result - exact
result|:

- ``+ -``: e_x + e_y; ``*``: |y| e_x + |x| e_y + e_x e_y; ``/``: (e_x |y| + |x| e_y) /
  (|y| (|y| - e_y)); ``1/x``, ``x^2``, ``sqrt`` likewise, second-order terms included (so a
  square of a double zero still bounds the float's e^2); ``2x``, ``-x``, ``|x|``: exact; each
  rounded result adds u (|z| + e);
- an elementary function g (``sin``, ``exp``, ``pow``...): |g'| e_x plus a second-order term
  where |g''| is bounded (sin, cos, atan, tanh, exp, log, pow exactly; tan, sinh, cosh, asin,
  acos to first order, doubled, only for small e), + :data:`U_LIBM` (|z| + e) (a float libm is
  within a few ulps);
- ``fmin``/``fmax``: max(e_x, e_y) (1-Lipschitz);
- a constant: u|c| unless it is a float exactly;
- a decision (comparison, ``if_else_zero``, ``sign``, ``floor``...): exact when its operands are
  farther from the threshold than their bounds (the float build decides the same), else
  undecided: the bound is ``inf`` and the entry is not compared.

u = 2^-24. The self-test (:mod:`derive.codegen.selftest`) requires |y_f - y_d| <= SLACK E per
entry: SLACK covers the double result y_d standing in for the exact one (its own error is 2^-29
of E's order) and a libm's last ulps. The bound grows with the kernel's conditioning on each
vector (a solve with an ill-conditioned M, a cancellation), so a kernel is held to what its
algorithm can do in float there, and to much less than any full-scale constant where it is
well conditioned.

>>> import casadi as ca
>>> x, y = ca.SX.sym("x"), ca.SX.sym("y")
>>> f = ca.Function("f", [x, y], [x * y + 1, x - y])
>>> E = bound(f, [np.array([[3.0], [1.0]]), np.array([[0.5], [1.0]])])
>>> [float(v) for v in E[1][:, 0] / U]  # |x - y| is rounded once; 1 - 1 = 0 is exact
[2.5, 0.0]
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import casadi as ca
import numpy as np

from .errors import CodegenError
from .reference import _dense_positions

U = 2.0 ** -24  # unit roundoff of IEEE 754 single precision
U_LIBM = 2.0 * U  # a float libm function: within 2 ulps (glibc, newlib and picolibc are closer)
SLACK = 2.0  # |y_f - y_d| <= SLACK E: second-order terms, the double reference's own error

Array = np.ndarray
# (value, error) of the operands -> (value, error before the result's own rounding)
_Rule = Callable[..., tuple[Array, Array]]

def _sqrt(x: Array, e: Array) -> tuple[Array, Array]:
    z = np.sqrt(x)
    near = np.sqrt(np.maximum(x, 0.0) + e)  # both results lie in [0, sqrt(x + e)]
    return z, np.where(x > e, e / (z + np.sqrt(np.maximum(x - e, 0.0))), near)


def _inv(x: Array, e: Array) -> tuple[Array, Array]:
    ax = np.abs(x)
    return 1.0 / x, np.where(ax > e, e / (ax * (ax - e)), np.inf)


def _div(x: Array, ex: Array, y: Array, ey: Array) -> tuple[Array, Array]:
    ay = np.abs(y)
    return x / y, np.where(ay > ey, (ex * ay + np.abs(x) * ey) / (ay * (ay - ey)), np.inf)


# Each rule bounds |g(x + dx, y + dy) - g(x, y)| for |dx| <= e_x, |dy| <= e_y rigorously (the
# second-order terms included); the result's own rounding u (|z| + e) is added by the walker.
_ROUNDED1: dict[int, _Rule] = {
    ca.OP_SQRT: _sqrt,
    ca.OP_SQ: lambda x, e: (x * x, (2.0 * np.abs(x) + e) * e),
    ca.OP_INV: _inv,
}
_EXACT1: dict[int, _Rule] = {
    ca.OP_ASSIGN: lambda x, e: (x, e),
    ca.OP_NEG: lambda x, e: (-x, e),
    ca.OP_TWICE: lambda x, e: (x + x, 2.0 * e),
    ca.OP_FABS: lambda x, e: (np.abs(x), e),
}
_ROUNDED2: dict[int, _Rule] = {
    ca.OP_ADD: lambda x, ex, y, ey: (x + y, ex + ey),
    ca.OP_SUB: lambda x, ex, y, ey: (x - y, ex + ey),
    ca.OP_MUL: lambda x, ex, y, ey: (x * y, np.abs(y) * ex + np.abs(x) * ey + ex * ey),
    ca.OP_DIV: _div,
}
_LIPSCHITZ2: dict[int, Callable[[Array, Array], Array]] = {
    ca.OP_FMAX: lambda x, y: np.where((x >= y) | (y != y), x, y),
    ca.OP_FMIN: lambda x, y: np.where((x <= y) | (y != y), x, y),
}


def _first_order(g: Callable[[Array], Array], dg: Callable[[Array], Array]) -> _Rule:
    """A smooth function without a global second-derivative bound: |g'(x)| e, doubled, while
    e <= 1e-3 max(1, |x|) (far inside its radius for the arguments the kernels use), else
    undecided."""
    def rule(x: Array, e: Array) -> tuple[Array, Array]:
        return g(x), np.where(e <= 1e-3 * np.maximum(1.0, np.abs(x)), 2.0 * dg(x) * e, np.inf)
    return rule


def _log(x: Array, e: Array) -> tuple[Array, Array]:
    ax = np.abs(x)
    return np.log(x), np.where(ax > e, np.log(ax / np.maximum(ax - e, 1e-300)), np.inf)


# Elementary functions, rigorous where a bound on g'' is at hand (|sin''|, |cos''| <= 1,
# |atan''| <= 2/3^1.5 < 1, |tanh''| < 1).
_LIBM1: dict[int, _Rule] = {
    ca.OP_SIN: lambda x, e: (np.sin(x), np.abs(np.cos(x)) * e + e * e / 2),
    ca.OP_COS: lambda x, e: (np.cos(x), np.abs(np.sin(x)) * e + e * e / 2),
    ca.OP_ATAN: lambda x, e: (np.arctan(x), e / (1.0 + x * x) + e * e / 2),
    ca.OP_TANH: lambda x, e: (np.tanh(x), e / np.cosh(x) ** 2 + e * e / 2),
    ca.OP_EXP: lambda x, e: (np.exp(x), np.exp(x) * np.expm1(e)),
    ca.OP_LOG: _log,
    ca.OP_TAN: _first_order(np.tan, lambda x: 1.0 / np.cos(x) ** 2),
    ca.OP_SINH: _first_order(np.sinh, np.cosh),
    ca.OP_COSH: _first_order(np.cosh, lambda x: np.abs(np.sinh(x))),
    ca.OP_ASIN: _first_order(np.arcsin, lambda x: 1.0 / np.sqrt(1.0 - x * x)),
    ca.OP_ACOS: _first_order(np.arccos, lambda x: 1.0 / np.sqrt(1.0 - x * x)),
}
_STEP: dict[int, Callable[[Array], Array]] = {  # piecewise constant: decisions
    ca.OP_FLOOR: np.floor, ca.OP_CEIL: np.ceil, ca.OP_SIGN: np.sign,
    ca.OP_NOT: lambda v: (v == 0).astype(float),
}
_DECIDE2: dict[int, tuple[Callable[[Array, Array], Array], bool]] = {
    # value, and whether the decision is a threshold test of x - y (else of x and y vs zero)
    ca.OP_LT: (lambda x, y: (x < y).astype(float), True),
    ca.OP_LE: (lambda x, y: (x <= y).astype(float), True),
    ca.OP_EQ: (lambda x, y: (x == y).astype(float), True),
    ca.OP_NE: (lambda x, y: (x != y).astype(float), True),
    ca.OP_AND: (lambda x, y: ((x != 0) & (y != 0)).astype(float), False),
    ca.OP_OR: (lambda x, y: ((x != 0) | (y != 0)).astype(float), False),
}


_BINARY = frozenset(_ROUNDED2) | frozenset(_LIPSCHITZ2) | frozenset(_DECIDE2) | {
    ca.OP_IF_ELSE_ZERO, ca.OP_POW, ca.OP_CONSTPOW, ca.OP_ATAN2, ca.OP_HYPOT}


def _decided(margin: Array, e: Array) -> Array:
    """inf where a decision on ``margin`` (distance to the threshold) may flip, else 0."""
    return np.where(np.abs(margin) > e, 0.0, np.inf)


def bound(f: ca.Function, inputs: Sequence[Array]) -> list[Array]:
    """Bounds of the float evaluation error of every output entry of ``f``.

    Args:
        inputs: one array per input, shape (vectors, dense size), column-major, float-
            representable (their own error is zero).

    Returns:
        One array per output, shape (vectors, dense size): ``E`` per entry (``inf``: an
        undecided decision on the way; 0: exact).

    Raises:
        CodegenError: an instruction without a rule (named).
    """
    count = int(np.asarray(inputs[0]).shape[0]) if len(inputs) else 1
    dense_in = [np.asarray(x, dtype=float).reshape(count, -1) for x in inputs]
    outs = [np.zeros((count, f.numel_out(i))) for i in range(f.n_out())]
    pos_in = [_dense_positions(f.sparsity_in(i)) for i in range(f.n_in())]
    pos_out = [_dense_positions(f.sparsity_out(i)) for i in range(f.n_out())]
    val: dict[int, Array] = {}
    err: dict[int, Array] = {}
    zero = np.zeros(count)
    with np.errstate(all="ignore"):
        for k in range(f.n_instructions()):
            op, a, r = f.instruction_id(k), f.instruction_input(k), f.instruction_output(k)
            if op == ca.OP_INPUT:
                val[r[0]], err[r[0]] = dense_in[a[0]][:, pos_in[a[0]][a[1]]].copy(), zero
                continue
            if op == ca.OP_OUTPUT:
                outs[r[0]][:, pos_out[r[0]][r[1]]] = err[a[0]]
                continue
            if op == ca.OP_CONST:
                c = float(f.instruction_constant(k))
                val[r[0]] = np.full(count, c)
                err[r[0]] = np.full(count, 0.0 if float(np.float32(c)) == c else U * abs(c))
                continue
            x, ex = val[a[0]], err[a[0]]
            if op in _EXACT1:
                z, e = _EXACT1[op](x, ex)
            elif op in _ROUNDED1:
                z, e = _ROUNDED1[op](x, ex)
                e = e + U * (np.abs(z) + e)
            elif op in _LIBM1:
                z, e = _LIBM1[op](x, ex)
                e = e + U_LIBM * (np.abs(z) + e)
            elif op in (ca.OP_FLOOR, ca.OP_CEIL, ca.OP_SIGN, ca.OP_NOT):
                z = _STEP[op](x)
                margin = x if op in (ca.OP_SIGN, ca.OP_NOT) else \
                    np.minimum(x - np.floor(x), np.ceil(x) - x)
                e = np.where(ex == 0, 0.0, _decided(np.where(margin == 0, 0.0, margin), ex))
            elif op not in _BINARY:
                raise CodegenError(f"{f.name()}: instruction {k} (CasADi operation {op}) has "
                                   "no float error rule (derive.codegen.float_bound)")
            else:
                y, ey = val[a[1]], err[a[1]]
                if op in _ROUNDED2:
                    z, e = _ROUNDED2[op](x, ex, y, ey)
                    e = e + U * (np.abs(z) + e)
                elif op in _LIPSCHITZ2:
                    z, e = _LIPSCHITZ2[op](x, y), np.maximum(ex, ey)
                elif op in _DECIDE2:
                    fn2, diff = _DECIDE2[op]
                    z = fn2(x, y)
                    e = np.where((ex == 0) & (ey == 0), 0.0,
                                 _decided(x - y, ex + ey) if diff else
                                 np.maximum(_decided(x, ex), _decided(y, ey)))
                elif op == ca.OP_IF_ELSE_ZERO:
                    z = np.where(x != 0, y, 0.0)
                    e = np.where(ex == 0, np.where(x != 0, ey, 0.0), np.inf)
                elif op in (ca.OP_POW, ca.OP_CONSTPOW):
                    # mean value theorem on [|x| - e, |x| + e] (x^(y-1) is monotone there)
                    z, ax = np.power(x, y), np.abs(x)
                    lo, hi = np.power(np.maximum(ax - ex, 0.0), y - 1.0), np.power(ax + ex, y - 1.0)
                    e = np.where(ax > ex, np.abs(y) * np.maximum(lo, hi) * ex, np.inf)
                    e = e + np.where(ey > 0, 2.0 * np.abs(z * np.log(ax)) * ey, 0.0)
                    e = e + U_LIBM * (np.abs(z) + e)
                elif op in (ca.OP_ATAN2, ca.OP_HYPOT):  # 1-Lipschitz in (x, y) / in its radius
                    h = np.hypot(x, y)
                    z = np.arctan2(x, y) if op == ca.OP_ATAN2 else h
                    e = np.hypot(ex, ey)
                    if op == ca.OP_ATAN2:
                        e = np.where(h > e, e / (h - e), np.inf)
                    e = e + U_LIBM * (np.abs(z) + e)
                else:
                    raise CodegenError(f"{f.name()}: instruction {k} (CasADi operation {op}) "
                                       "has no float error rule (derive.codegen.float_bound)")
            val[r[0]] = z
            err[r[0]] = np.where(np.isfinite(e), e, np.inf)
    return outs
