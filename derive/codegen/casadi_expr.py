"""SymPy -> CasADi SX conversion by a memoized tree walker.

Shared SymPy sub-trees map to one SX node (the memo is keyed by the SymPy node), so the generated
C computes them once. Integer powers become multiplications (``constpow``: ``sq``, no ``pow``),
half-integer powers ``sqrt(x)**p``; other rational powers ``pow(x, c)`` (NaN for x < 0, as in C).
A product's negative-power factors are collected into one division.

:meth:`Walker.matrices` converts the outputs of one kernel together after ``sympy.cse``: SymPy
flattens sums and products (tau_c = (tau_ad + mu sat(tau_ad)) / (1 + mu) is one Add of every term
of tau_ad), so the same partial sums and products recur under different nodes; CSE names them once
(an exact rewriting: the expressions are unchanged as functions, which the exact CasADi-vs-SymPy
tests check).
"""

from __future__ import annotations

from collections.abc import Mapping

import casadi as ca
import sympy as sp

from .errors import CodegenError

_FUNCS = {
    sp.sin: ca.sin, sp.cos: ca.cos, sp.tan: ca.tan, sp.asin: ca.asin, sp.acos: ca.acos,
    sp.atan: ca.atan, sp.sinh: ca.sinh, sp.cosh: ca.cosh, sp.tanh: ca.tanh,
    sp.exp: ca.exp, sp.log: ca.log, sp.Abs: ca.fabs, sp.sign: ca.sign,
}


def _pow(base: ca.SX, e: sp.Expr) -> ca.SX:
    if e.is_Integer:
        k = int(e)
        return ca.constpow(base, k) if k >= 0 else 1 / ca.constpow(base, -k)
    if e.is_Rational and e.q == 2:
        k = int(e.p)
        root = ca.sqrt(base)
        return ca.constpow(root, k) if k > 0 else 1 / ca.constpow(root, -k)
    if e.is_Rational:
        return ca.power(base, float(e))
    raise CodegenError(f"non-rational exponent {e} is not supported in generated code")


# sympy.cse walks and orders every subexpression as a tree (sort keys, node counts): minutes on
# kernels whose tree is huge though its DAG is small (spacecraft_mrp's follower kernel: 11 000
# distinct nodes, 45 million as a tree, from the cross-agent phi kept as sums of products). Above
# this tree size the kernels are converted without it (the memoized walk still shares every
# repeated subtree). The shipped systems' kernels are far below it (spacecraft_full's largest:
# 113 000), so their C is unchanged.
CSE_MAX_TREE = 1_000_000


def tree_size(exprs: list[sp.Basic], limit: int | None = None) -> int:
    """Nodes of ``exprs`` counted as trees (shared subtrees counted at every occurrence),
    computed over the DAG (each distinct node visited once). With ``limit``, stops as soon as
    the running total exceeds it (the value returned is then only known to be > limit)."""
    size: dict[int, int] = {}
    total = 0
    for root in exprs:
        stack = [(root, False)]
        while stack:
            e, done = stack.pop()
            if id(e) in size:
                continue
            if done:
                size[id(e)] = 1 + sum(size[id(a)] for a in e.args)
                continue
            stack.append((e, True))
            stack.extend((a, False) for a in e.args if id(a) not in size)
        total += size[id(root)]
        if limit is not None and total > limit:
            break
    return total


class Walker:
    """Convert SymPy expressions to SX with one memo shared over all calls.

    Args:
        symbols: SymPy Symbol -> SX scalar (symbols are matched by name and assumptions).
    """

    def __init__(self, symbols: Mapping[sp.Symbol, ca.SX]) -> None:
        self.symbols = dict(symbols)
        self.memo: dict[sp.Basic, ca.SX] = {}

    def matrix(self, E: sp.MatrixBase) -> ca.SX:
        """rows x cols SymPy matrix -> dense rows x cols SX."""
        out = ca.SX.zeros(E.rows, E.cols)
        for r in range(E.rows):
            for c in range(E.cols):
                out[r, c] = self.scalar(E[r, c])
        return out

    def matrices(self, exprs: Mapping[str, sp.MatrixBase]) -> dict[str, ca.SX]:
        """Several SymPy matrices (name -> rows x cols) -> dense SX of the same shapes, converted
        together after common-subexpression elimination (``sympy.cse``, canonical order, so the
        result is deterministic); the eliminated subexpressions become memoized symbols."""
        names = list(exprs)
        flat = [sp.sympify(e) for k in names for e in sp.Matrix(exprs[k])]
        if tree_size(flat, CSE_MAX_TREE) > CSE_MAX_TREE:
            replacements, reduced = [], flat  # the memo alone shares the repeated subtrees
        else:
            replacements, reduced = sp.cse(flat,
                                           symbols=sp.numbered_symbols("cse", cls=sp.Dummy))
        for sym, e in replacements:
            self.symbols[sym] = self.scalar(e)
        out: dict[str, ca.SX] = {}
        i = 0
        for k in names:
            E = sp.Matrix(exprs[k])
            X = ca.SX.zeros(E.rows, E.cols)
            for r in range(E.rows):  # sp.Matrix iterates row-major
                for c in range(E.cols):
                    X[r, c] = self.scalar(reduced[i])
                    i += 1
            out[k] = X
        return out

    def scalar(self, e: sp.Basic) -> ca.SX:
        """One SymPy scalar expression -> SX scalar."""
        e = sp.sympify(e)
        if e in self.memo:
            return self.memo[e]
        r = self._convert(e)
        self.memo[e] = r
        return r

    def _convert(self, e: sp.Basic) -> ca.SX:
        if e.is_Symbol:
            if e not in self.symbols:
                raise CodegenError(f"symbol {e} has no CasADi counterpart")
            return self.symbols[e]
        if e.is_Integer:
            return ca.SX(int(e))
        if e.is_Rational or e.is_Float or e.is_NumberSymbol:
            return ca.SX(float(e))
        if e.is_Add:
            args = [self.scalar(a) for a in e.args]
            out = args[0]
            for a in args[1:]:
                out = out + a
            return out
        if e.is_Mul:
            den = [a for a in e.args if a.is_Pow and a.exp.is_Rational and a.exp.is_negative]
            num = [a for a in e.args if a not in den]
            out = self.scalar(num[0]) if num else ca.SX(1)
            for a in num[1:]:
                out = out * self.scalar(a)
            for a in den:
                out = out / self.scalar(1 / a)
            return out
        if e.is_Pow:
            return _pow(self.scalar(e.base), e.exp)
        if e.func in _FUNCS:
            return _FUNCS[e.func](*[self.scalar(a) for a in e.args])
        if isinstance(e, sp.atan2):
            return ca.atan2(self.scalar(e.args[0]), self.scalar(e.args[1]))
        if isinstance(e, (sp.Min, sp.Max)):
            op = ca.fmin if isinstance(e, sp.Min) else ca.fmax
            args = [self.scalar(a) for a in e.args]
            out = args[0]
            for a in args[1:]:
                out = op(out, a)
            return out
        raise CodegenError(f"SymPy node {e.func.__name__} is not supported: {e}")
