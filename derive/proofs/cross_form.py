"""Cross-agent regressors M_j M_i^-1 [C_i, G_i] built in the exact ring when det M_i separates.

When det M_i = k * prod_p p^e_p * b(q) (a number, a monomial in the leader's parameters and a
non-constant factor free of parameters; the MRP spacecraft: 4096 J_x J_y J_z (1 + s^T s)^6),
M_i^-1 has a finite form over the leader's inverse monomials: this module forms it in lowest
terms (adj M_i divided exactly by the factors of b, the remaining powers kept as state
denominators 1/f, the monomial as inverse-parameter generators 1/p), splits M_i^-1 Y_i
(Y = I, C_i, G_i) by its parameter monomials (products of p_i and 1/p_i), M_j by the follower's,
and multiplies the two forms: every theta is one follower monomial times one leader monomial,
and phi[row] = sum_s (M_j)_a[row, s] (M_i^-1 Y_i)_b[s, :], kept as that sum of products (the
expanded entries of the MRP's M2M1C1 hold 35 000 terms each; code generation and the proofs
expand or share them themselves). Groups whose expanded coefficient matrices agree up to a
number are merged and ordered exactly as :mod:`derive.exact.linear_form` does.

Every ring product is charged to one work budget (:data:`MAX_WORK` term products): over it the
regressors are undecided with the budget named, never an unbounded run.

Their checks (``Theta* phi == M_j M_i^-1 Y_i``, proved without an inverse) are
:mod:`derive.proofs.cross_proof`.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass, replace
from fractions import Fraction
from typing import Any, cast

import sympy as sp

from ..exact.linear_form import _entry, _key, _rational
from ..exact.polynomial import (
    BITS,
    FIELD,
    BudgetExceeded,
    ExponentOverflow,
    Poly,
    _reduced,
    exponents,
)
from ..exact.ring import Ring
from ..mechanics.agent import Agent
from ..regressors.regressor import Regressor, _assemble

MAX_WORK = 20_000_000  # term products for forming the three cross-agent regressors
NAMES = ("M2M1", "M2M1C1", "M2M1G1")
FACTOR_TERMS = 100  # a determinant of at most this many terms is factored if not yet a product


@dataclass(frozen=True)
class Separation:
    """det M_i = number * prod_p p^monomial[p] * prod_f f^e (``state``: (f, e), f without
    parameters)."""

    number: sp.Rational
    monomial: dict[sp.Symbol, int]
    state: tuple[tuple[sp.Expr, int], ...]


def separation(d: sp.Expr, params: tuple[sp.Symbol, ...]) -> Separation | None:
    """The factors of ``d`` as written (a product of powers), or None when one is neither a
    number, a parameter nor free of parameters, or when no factor depends on the state
    (constant M: the SymPy path of :mod:`derive.derivation` forms it directly)."""
    pset = set(params)
    number, mono, state = sp.Integer(1), dict.fromkeys(params, 0), []
    for f in sp.Mul.make_args(d):
        base, e = f.as_base_exp()
        if not (e.is_Integer and e > 0):
            return None
        if base.is_Rational:
            number *= f
        elif base in pset:
            mono[base] += int(e)
        elif base.free_symbols & pset:
            return None
        else:
            state.append((base, int(e)))
    if not state or number == 0:
        return None
    return Separation(number, {p: k for p, k in mono.items() if k}, tuple(state))


def exquo(p: Poly, f: Poly) -> Poly | None:
    """p / f when f divides p exactly in the polynomial ring of the generators, else None
    (division by leading terms in the packed order, a lex order: the leading monomial comes
    from a heap; each step charges len(f) + 1 to the ring's work budget). A monic integer f
    (the usual state factor, 1 + s^T s) divides in integers, any other in fractions."""
    R = p.R
    lead = max(f.t)
    need = exponents(lead)
    monic = f.d == 1 and f.t[lead] == 1
    if monic:
        rem: dict[int, int | Fraction] = dict(p.t)
        fterms: list[tuple[int, int | Fraction]] = list(f.t.items())
    else:
        rem = {m: Fraction(c, p.d) for m, c in p.t.items()}
        fterms = [(m, Fraction(c, f.d)) for m, c in f.t.items()]
    lead_c = Fraction(f.t[lead], f.d)
    heap = [-m for m in rem]
    heapq.heapify(heap)
    out: dict[int, int | Fraction] = {}
    while rem:
        m = -heapq.heappop(heap)
        if m not in rem:
            continue  # cancelled since it was pushed
        if any(((m >> (BITS * g)) & FIELD) < e for g, e in need):
            return None
        qm = m - lead
        qc = rem[m] if monic else rem[m] / lead_c
        out[qm] = qc
        R.charge(len(fterms) + 1)
        for fm, fc in fterms:
            k = fm + qm
            old = rem.get(k)
            v = (old or 0) - qc * fc
            if v:
                if old is None:
                    heapq.heappush(heap, -k)
                rem[k] = v
            else:
                rem.pop(k, None)
    if monic:
        return Poly(R, *_reduced(cast(dict[int, int], out), p.d)) if out else R.zero()
    return Poly.of(R, out)


class _Forms:
    """The ring of one construction: both agents' parameters, the leader's inverse parameters."""

    def __init__(self, leader: Agent, follower: Agent, max_work: int) -> None:
        self.R = R = Ring(max_work)
        self.pi, self.pj = leader.parameters, follower.parameters
        for p in self.pi + self.pj:
            R.gen_index(p)
        self.inv = {R.index[p]: R.inverse_gen(p) for p in self.pi}
        self.mask_i = self._fields([R.index[p] for p in self.pi] + list(self.inv.values()))
        self.mask_j = self._fields([R.index[p] for p in self.pj])

    @staticmethod
    def _fields(gens: list[int]) -> int:
        out = 0
        for g in gens:
            out |= FIELD << (BITS * g)
        return out

    def cancel(self, p: Poly) -> Poly:
        """p with every p_i (1/p_i) pair cancelled (monomials in lowest terms)."""
        t: dict[int, int] = {}
        for m, c in p.t.items():
            for g, k in self.inv.items():
                n = min((m >> (BITS * g)) & FIELD, (m >> (BITS * k)) & FIELD)
                if n:
                    m -= (n << (BITS * g)) + (n << (BITS * k))
            v = t.get(m, 0) + c
            if v:
                t[m] = v
            else:
                t.pop(m, None)
        return Poly(self.R, t, p.d if t else 1)

    def inverse(self, A: sp.MatrixBase, sep: Separation) -> list[list[Poly]]:
        """M_i^-1 = A / d in lowest terms (exact division by the state factors of d)."""
        R = self.R
        scale = R.const(1 / Fraction(int(sep.number.p), int(sep.number.q)))
        mono = 0
        for p, e in sep.monomial.items():
            mono += e << (BITS * self.inv[R.index[p]])
        scale = scale * Poly(R, {mono: 1})
        factors = [(R.conv(f), f, e) for f, e in sep.state]
        out = []
        for r in range(A.rows):
            row = []
            for c in range(A.cols):
                p = R.conv(A[r, c])
                for fp, f, e in factors:
                    k = 0
                    while k < e and p:
                        q = exquo(p, fp)
                        if q is None:
                            break
                        p, k = q, k + 1
                    if e - k and p:
                        p = p * Poly(R, {(e - k) << (BITS * R.inverse_gen(f)): 1})
                row.append(self.cancel(p * scale))
            out.append(row)
        return out

    def split(self, rows: list[list[Poly]], mask: int) -> dict[int, dict[tuple[int, int], Poly]]:
        """{parameter monomial: {(r, c): state coefficient}} of a matrix of ring elements."""
        out: dict[int, dict[tuple[int, int], dict[int, int]]] = {}
        dens: dict[tuple[int, int], int] = {}
        for r, row in enumerate(rows):
            for c, p in enumerate(row):
                dens[(r, c)] = p.d
                for m, k in p.t.items():
                    theta = m & mask
                    out.setdefault(theta, {}).setdefault((r, c), {})[m - theta] = k
        return {th: {rc: Poly(self.R, t, dens[rc]) for rc, t in g.items()}
                for th, g in out.items()}

    def mixed(self) -> sp.Expr | None:
        """A generator that is neither a parameter, an inverse parameter nor free of them."""
        params = set(self.pi + self.pj)
        special = {self.R.index[p] for p in params} | set(self.inv.values())
        for k, g in enumerate(self.R.gens):
            used = self.R.bases[k].free_symbols if k in self.R.bases else g.free_symbols
            if k not in special and used & params:
                return g
        return None


def matmul(R: Ring, X: list[list[Poly]], Y: list[list[Poly]]) -> list[list[Poly]]:
    out = []
    for r in range(len(X)):
        row = []
        for c in range(len(Y[0])):
            acc = R.zero()
            for s in range(len(Y)):
                if X[r][s] and Y[s][c]:
                    acc.accumulate(X[r][s] * Y[s][c])
            row.append(acc)
        out.append(row)
    return out


@dataclass
class Forms:
    """The cross-agent regressors of one pair and what :func:`derive.proofs.cross_proof.proofs`
    needs: the ring they were formed in and, per name, Z = M_i^-1 Y_i in it (Y = I, C_i, G_i;
    None when the regressors are undecided)."""

    regressors: dict[str, Regressor]
    ring: _Forms | None = None
    Z: dict[str, list[list[Poly]]] | None = None
    Y: dict[str, sp.MatrixBase] | None = None


def forms(leader: Agent, follower: Agent, max_work: int | None = None) -> Forms | None:
    """M2M1, M2M1C1, M2M1G1 (agent symbols _i, _j) when det M_i separates as described in the
    module docstring; None when it does not (or a term falls outside this construction: a
    parameter-free term of M_j, a factor mixing parameters and state), so the caller decides
    by other means. Over ``max_work`` (default :data:`MAX_WORK`) term products: every
    regressor undecided (``exists=False, decided=False``) with the budget in its reason."""
    max_work = MAX_WORK if max_work is None else max_work
    A, d = leader.inverse()
    sep = separation(d, leader.parameters)
    if sep is None and len(sp.Add.make_args(d)) <= FACTOR_TERMS:
        sep = separation(sp.factor(d), leader.parameters)  # e.g. a 1 x 1 M: d as cancelled
    if sep is None:
        return None
    F = _Forms(leader, follower, max_work)
    R = F.R
    n = follower.n
    Ys = {"M2M1": sp.eye(n), "M2M1C1": sp.Matrix(leader.C), "M2M1G1": sp.Matrix(leader.G)}
    try:
        Minv = F.inverse(A, sep)
        Mj = [[R.conv(follower.M[r, c]) for c in range(n)] for r in range(n)]
        X = {k: Minv if k == "M2M1" else
             [[F.cancel(p) for p in row] for row in
              matmul(R, Minv, [[R.conv(Y[r, c]) for c in range(Y.cols)]
                                for r in range(Y.rows)])]
             for k, Y in Ys.items()}
        if F.mixed() is not None:
            return None
        jg = F.split(Mj, F.mask_j)
        if 0 in jg:
            return None  # a parameter-free term of M_j: not a regressor term
        out = {}
        for k in NAMES:
            groups, terms = _product_groups(F, jg, F.split(X[k], F.mask_i), n)
            reg = _assemble(k, sp.zeros(n, Ys[k].cols), groups)
            out[k] = replace(reg, terms=terms)
    except (BudgetExceeded, ExponentOverflow) as err:
        why = (f"det M_i = {d} separates; the cross-agent forms were not formed within the "
               f"work budget (budget: max_work = {max_work} term products ({err}))")
        return Forms({k: Regressor(k, False, reason=f"{k}: undecided: {why}", decided=False)
                      for k in NAMES})
    return Forms(out, F, X, Ys)


def _product_groups(F: _Forms, jg: dict, ig: dict, n: int) -> tuple[list[list[Any]], int]:
    """(groups, terms): the groups [theta, {(r, c): phi entry}] of (sum_a theta_a A_a)
    (sum_b theta_b B_b), merged and ordered like :func:`derive.exact.linear_form.groups`, entries as
    sums of products, and the number of terms of those entries expanded."""
    R = F.R
    sym = {}

    def expr(p: Poly) -> sp.Expr:
        key = id(p)
        if key not in sym:
            sym[key] = (_entry(R, p), p)
        return sym[key][0]

    merged: dict[tuple, list] = {}
    terms = 0
    for ta, Ga in sorted(jg.items()):
        for tb, Gb in sorted(ig.items()):
            entries: dict[tuple[int, int], tuple[Poly, sp.Expr]] = {}
            cols = sorted({c for _, c in Gb})
            for r in range(n):
                for c in cols:
                    acc, parts = R.zero(), []
                    for s in range(n):
                        a, b = Ga.get((r, s)), Gb.get((s, c))
                        if a and b:
                            acc.accumulate(a * b)
                            parts.append(expr(a) * expr(b))
                    if acc:
                        entries[(r, c)] = (acc, sp.Add(*parts))
            if not entries:
                continue
            terms += sum(len(x) for x, _ in entries.values())
            first = entries[min(entries)][0]
            scale = (Fraction(next(iter(first.t.values())), first.d) if len(first) == 1
                     else Fraction(1))
            key = tuple(sorted((rc, _key(x.scale(1 / scale))) for rc, (x, _) in entries.items()))
            t_expr = _rational(scale) * R.expr(Poly(R, {ta + tb: 1}))
            if key in merged:
                merged[key][0] += t_expr
            else:
                merged[key] = [t_expr, {rc: e / _rational(scale) for rc, (_, e) in
                                        entries.items()}]
    out = sorted(merged.values(), key=lambda g: sp.default_sort_key(g[0].as_coeff_Mul()[1]))
    for group in out:
        scale, theta = sp.factor_terms(group[0]).as_coeff_Mul()
        group[0] = theta
        group[1] = {rc: scale * e for rc, e in group[1].items()}
    return out, terms
