"""One Lyapunov computation in the exact ring (:mod:`derive.exact.ring`) and its decisions.

A :class:`Loop` holds the pieces of V = e^T P e + sum_k scale_k tr(X_k^T Y_k X_k) (X_k the
estimate errors Theta~ or K~, Y_k their weights, possibly M^-1(q)) and the closed-loop flow of
every state (:mod:`derive.proofs.closedloop`). :meth:`Loop.residual` returns R = Vdot + e^T Q e
(without the weights' q-rate part) and Rq (that part), computed by the chain rule in the ring:
d/ds of a function generator follows its rule (sin -> cos, 1/b -> -(1/b)^2 db/ds, W(q) ->
Derivative(W, q_k) for the placeholders W = M^-1(q)). :meth:`Loop.decide` decides a part:

- zero in the ring (denominators cleared; sin, cos, W independent): holds, proved;
- no function generators left: a non-zero polynomial, fails; exact value at a random point;
- otherwise exact values at random rational points (sin/cos on the unit circle, W = M^-1 and
  dW/dq_k = -W dM/dq_k W there): non-zero fails with that witness; zero at every point is
  undecided (an identity only modulo W M = I or sin^2 + cos^2 = 1).

Every ring has a work budget (term products, deterministic); past it the check is undecided with
the budget named (:data:`MAX_WORK`). The decisions are :mod:`derive.proofs.sampling`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp

from ..exact.algebra import Decision
from ..exact.products import Products
from ..exact.ring import BudgetExceeded, Poly, Ring
from ..mechanics.agent import Agent
from .sampling import (  # noqa: F401  (the decision constants, also read as certificate.X)
    CLEAR_TERMS,
    EXACT_TERMS,
    MAX_RESIDUAL_TERMS,
    MAX_SYMPY_TERMS,
    POINTS,
    PRIMES,
    Sampling,
)

MAX_WORK = 50_000_000  # term products per theorem computation (one ring); then undecided


def budget_text(err: BudgetExceeded) -> str:
    """The budget a computation went over, as text."""
    return f"budget: max_work = {err.budget} term products (reached {err.work})"


def _matrix(R: Ring, M: sp.MatrixBase) -> list[list[Poly]]:
    return [[R.conv(M[r, c]) for c in range(M.cols)] for r in range(M.rows)]


def _matmul(R: Ring, A: list[list[Poly]], B: list[list[Poly]]) -> list[list[Poly]]:
    n, m, k = len(A), len(B[0]) if B else 0, len(B)
    out = []
    for r in range(n):
        row = []
        for c in range(m):
            acc = R.zero()
            for i in range(k):
                if A[r][i] and B[i][c]:
                    acc = acc + A[r][i] * B[i][c]
            row.append(acc)
        out.append(row)
    return out


def gradient(R: Ring, p: Poly, symbols: list[sp.Symbol]) -> dict[sp.Symbol, Poly]:
    """Partial derivatives of p by each plain generator in ``symbols``, in one pass over p."""
    idx = {R.index[s]: s for s in symbols if s in R.index}
    acc: dict[int, dict[int, int]] = {k: {} for k in idx}
    mask = R.spread(R.mask(idx[k] for k in idx))
    for m, c in p.t.items():
        if not m & mask:
            continue
        for g, e in R.exponents(m):
            if g in acc:
                key = m - (1 << (8 * g))
                d = acc[g]
                v = d.get(key, 0) + c * e
                if v:
                    d[key] = v
                else:
                    d.pop(key, None)
    return {idx[k]: Poly(R, t, p.d if t else 1) for k, t in acc.items()}


@dataclass
class Loop(Sampling):
    """The pieces of one Lyapunov computation, filled by the theorem builders.

    e (2n x 1) is an expression of the state; V = e^T P e + sum scale tr(X^T Y X) over
    ``weights`` entries (X, Y, scale, the estimate symbols X holds). ``flows`` maps every state
    symbol (q, qd, reference or leader state, estimates) to its time derivative. ``placeholders``
    lists (agent, W) with W (n x n) symmetric placeholder functions W(q) = M^-1(q).
    """

    e: sp.Matrix
    P: sp.Matrix
    A: sp.Matrix
    weights: list[tuple[sp.Matrix, sp.Matrix, sp.Expr, list[sp.Symbol]]] = field(
        default_factory=list
    )
    flows: dict[sp.Symbol, sp.Expr] = field(default_factory=dict)
    estimates: set[sp.Symbol] = field(default_factory=set)
    weight_states: tuple[sp.Symbol, ...] = ()
    placeholders: list[tuple[Agent, sp.Matrix]] = field(default_factory=list)
    injection: list[sp.Symbol] = field(default_factory=list)
    ring: Ring = field(default_factory=lambda: Ring(MAX_WORK))
    _rules: dict[tuple[int, sp.Symbol], Poly | None] = field(default_factory=dict)
    _powers: list[tuple[int, int]] = field(default_factory=list)  # of the last decide
    _plans: dict[int, Products] = field(default_factory=dict)  # id(poly) -> its products

    def term(
        self, X: sp.Matrix, Y: sp.Matrix, scale: sp.Expr, symbols: list, rates: list
    ) -> None:
        """Add the V term scale tr(X^T Y X) whose estimates ``symbols`` move at ``rates``."""
        for sym, rate in zip(symbols, rates, strict=True):
            self.flows[sym] = rate
            self.estimates.add(sym)
        self.weights.append((X, Y, scale, symbols))

    # -- chain rule ----------------------------------------------------------------------------
    def _placeholder_rules(self) -> None:
        R = self.ring
        for a, W in self.placeholders:
            for r in range(a.n):
                for c in range(r, a.n):
                    g = R.gen_index(W[r, c])
                    for qk in a.q:
                        self._rules[(g, qk)] = R.gen(sp.Derivative(W[r, c], qk))

    def _rule(self, g: int, s: sp.Symbol) -> Poly | None:
        """d(generator g)/ds (None: g does not depend on s)."""
        key = (g, s)
        if key in self._rules:
            return self._rules[key]
        R = self.ring
        x = R.gens[g]
        out: Poly | None = None
        if g in R.bases:
            b = R.bases[g]
            if s in b.free_symbols:
                out = -(R.gen(x) ** 2) * self.total_diff(R.base_poly[g], s)
        elif isinstance(x, sp.sin | sp.cos) and s in x.free_symbols:
            da = R.conv(sp.diff(x.args[0], s))
            out = R.conv(sp.cos(x.args[0])) * da
            if isinstance(x, sp.cos):
                out = -(R.conv(sp.sin(x.args[0])) * da)
        elif not x.is_Symbol and s in x.free_symbols:
            raise ValueError(f"no derivative rule for {x} by {s}")
        self._rules[key] = out
        return out

    def total_diff(self, p: Poly, s: sp.Symbol) -> Poly:
        """dp/ds through every generator that depends on s."""
        R = self.ring
        out = p.diff(R.index[s]) if s in R.index else R.zero()
        for g in sorted(R.used(p)):
            if R.gens[g] is s or R.gens[g].is_Symbol:
                continue
            dg = self._rule(g, s)
            if dg:
                out = out + p.diff(g) * dg
        return out

    # -- the residual --------------------------------------------------------------------------
    def residual(self) -> tuple[Poly, Poly]:
        """(R without the weights' q-rate part, the weights' q-rate part), exact in the ring.

        Raises:
            BudgetExceeded: over the ring's work budget.
        """
        R = self.ring
        for x in (*self.e, *self.P):
            R.conv(x)
        for s in sorted(self.flows, key=sp.default_sort_key):
            R.gen_index(s)
        self._placeholder_rules()
        e = [R.conv(x) for x in self.e]
        P, A = _matrix(R, self.P), _matrix(R, self.A)
        n2 = len(e)
        Pe = [sum((P[r][c] * e[c] for c in range(n2) if P[r][c]), R.zero()) for r in range(n2)]
        Ve = sum((e[r] * Pe[r] for r in range(n2)), R.zero())
        Ae = [sum((A[r][c] * e[c] for c in range(n2) if A[r][c]), R.zero()) for r in range(n2)]
        total = R.zero()  # e^T Q e = -2 e^T P A e, then the chain rule
        pairs: list[tuple[int, Poly, Poly]] = []  # total = sum k a b (for evaluation)

        def add(k: int, a: Poly, b: Poly) -> None:
            pairs.append((k, a, b))
            total.accumulate((a * b).scale(k) if k != 1 else a * b)

        for r in range(n2):
            add(-2, Pe[r], Ae[r])
        flows = {s: R.conv(f) for s, f in self.flows.items()}
        for s, f in flows.items():
            if s not in self.estimates and f:
                d = self.total_diff(Ve, s)
                if d:
                    add(1, d, f)
        Vsum = R.zero()
        for X, Y, scale, syms in self.weights:
            Xr, Yr = _matrix(R, X), _matrix(R, Y)
            YX = _matmul(R, Yr, Xr)
            V = R.zero()
            for r in range(X.rows):
                for c in range(X.cols):
                    if Xr[r][c] and YX[r][c]:
                        V.accumulate(Xr[r][c] * YX[r][c])
            V = V * R.conv(scale)
            for s, d in gradient(R, V, syms).items():
                if d and flows[s]:
                    add(1, d, flows[s])
            Vsum.accumulate(V)
        Rq = R.zero()
        q_pairs: list[tuple[int, Poly, Poly]] = []
        for s in self.weight_states:
            flow = flows.get(s)
            if flow:
                d = self.total_diff(Vsum, s)
                if d:
                    q_pairs.append((1, d, flow))
                    Rq.accumulate(d * flow)
        self._plans[id(total)] = Products(R, pairs)
        self._plans[id(Rq)] = Products(R, q_pairs)
        return total, Rq

    def split(self, p: Poly, mask: int) -> tuple[Poly, Poly]:
        """(terms of p holding a generator of ``mask``, terms free of them), each evaluated
        through p's products when p has them."""
        holding, free = p.select(mask), p.select(mask, present=False)
        plan = self._plans.get(id(p))
        if plan is not None:
            self._plans[id(holding)] = plan.restricted(mask, True)
            self._plans[id(free)] = plan.restricted(mask, False)
        return holding, free


def undecided_budget(err: BudgetExceeded) -> Decision:
    """The decision of a check whose computation went over its ring's work budget."""
    why = f"undecided: over the work budget ({budget_text(err)})"
    return Decision(None, None, None, why, {"max_work": err.budget, "reached": err.work})
