"""SymPy <-> SymEngine conversion that walks each distinct subtree once.

SymEngine's own conversion (``se.sympify`` / ``sp.sympify``) walks shared subtrees once per
occurrence, and restoring the SymPy assumptions of renamed symbols afterwards (``free_symbols`` and
``xreplace`` over the result) cost 8-10 s of the MRP regressors: here both directions memoize by
node and build each symbol with its assumptions directly. The results are the same expressions as
SymEngine's conversion followed by the renaming (``tests/test_ring.py``).
"""

from __future__ import annotations

from collections.abc import Iterable

import symengine as se
import sympy as sp
from symengine.lib.symengine_wrapper import add as _se_add
from symengine.lib.symengine_wrapper import mul as _se_mul


def to_symengine(e: sp.Expr) -> se.Basic:
    """The SymEngine form of a SymPy expression (symbols keep their names; assumptions are
    dropped). Shared subtrees are converted once (SymEngine's own conversion walks them per
    occurrence)."""
    return _to_symengine(e)[0]


def _to_symengine(e: sp.Expr) -> tuple[se.Basic, dict[str, sp.Symbol]]:
    """(:func:`to_symengine` of e, its plain symbols by name) in one walk over e's distinct
    subtrees."""
    memo: dict[sp.Basic, se.Basic] = {}
    symbols: dict[str, sp.Symbol] = {}

    def go(a: sp.Basic) -> se.Basic:
        hit = memo.get(a)
        if hit is not None:
            return hit
        if a.is_Symbol and not isinstance(a, sp.Dummy):
            out = se.Symbol(a.name)
            symbols[a.name] = a
        elif a.is_Mul:
            out = _se_mul(*[go(x) for x in a.args])
        elif a.is_Add:
            out = _se_add(*[go(x) for x in a.args])
        elif a.is_Pow:
            b, x = a.as_base_exp()
            out = go(b) ** go(x)
        elif a.is_Integer:
            out = se.Integer(int(a.p))
        elif a.is_Rational:
            out = se.Integer(int(a.p)) / se.Integer(int(a.q))
        else:
            out = se.sympify(a)
            symbols.update((x.name, x) for x in a.free_symbols if not isinstance(x, sp.Dummy))
        memo[a] = out
        return out

    return go(sp.sympify(e)), symbols


def from_symengine(e: se.Basic, symbols: Iterable[sp.Symbol]) -> sp.Expr:
    """Back to SymPy, restoring the assumptions of ``symbols`` (matched by name). Shared
    subtrees are converted once, and each symbol is created with its assumptions (no
    ``xreplace`` pass over the result): the same expression as ``sympify`` then renaming."""
    by_name = {s.name: s for s in symbols}
    memo: dict[se.Basic, sp.Expr] = {}

    def go(a: se.Basic) -> sp.Expr:
        hit = memo.get(a)
        if hit is not None:
            return hit
        if isinstance(a, se.Add):
            out = sp.Add(*[go(x) for x in a.args])
        elif isinstance(a, se.Mul):
            out = sp.Mul(*[go(x) for x in a.args])
        elif isinstance(a, se.Pow):
            b, x = a.args
            out = go(b) ** go(x)
        elif type(a) is se.Symbol:
            out = by_name.get(a.name) or sp.Symbol(a.name)
        elif a.is_Number:
            out = a._sympy_()
        else:  # functions, derivatives, constants: SymEngine's conversion, then renamed
            out = sp.sympify(a)
            ren = {s: by_name[s.name] for s in out.free_symbols if by_name.get(s.name, s) != s}
            out = out.xreplace(ren) if ren else out
        memo[a] = out
        return out

    return go(se.sympify(e))
