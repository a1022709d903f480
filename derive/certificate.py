"""One Lyapunov computation in the exact ring (:mod:`derive.ring`) and its decisions.

A :class:`Loop` holds the pieces of V = e^T P e + sum_k scale_k tr(X_k^T Y_k X_k) (X_k the
estimate errors Theta~ or K~, Y_k their weights, possibly M^-1(q)) and the closed-loop flow of
every state (:mod:`derive.closedloop`). :meth:`Loop.residual` returns R = Vdot + e^T Q e
(without the weights' q-rate part) and Rq (that part), computed by the chain rule in the ring:
d/ds of a function generator follows its rule (sin -> cos, 1/b -> -(1/b)^2 db/ds, W(q) ->
Derivative(W, q_k) for the placeholders W = M^-1(q)). :meth:`Loop.decide` decides a part:

- zero in the ring (denominators cleared; sin, cos, W independent): holds, proved;
- no function generators left: a non-zero polynomial, fails; exact value at a random point;
- otherwise exact values at random rational points (sin/cos on the unit circle, W = M^-1 and
  dW/dq_k = -W dM/dq_k W there): non-zero fails with that witness; zero at every point is
  undecided (an identity only modulo W M = I or sin^2 + cos^2 = 1).

Every ring has a work budget (term products, deterministic); past it the check is undecided with
the budget named (:data:`MAX_WORK`).
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field
from fractions import Fraction

import symengine as se
import sympy as sp

from .agent import Agent
from .algebra import Decision, Point, decide_zero, from_symengine, to_symengine
from .ring import BudgetExceeded, Poly, Ring

MAX_RESIDUAL_TERMS = 400  # failing parts with more terms keep no expression (witness and why)
MAX_WORK = 50_000_000  # term products per theorem computation (one ring); then undecided
MAX_SYMPY_TERMS = 2_000  # a part with sin/cos left is handed to decide_zero only up to this size
POINTS = 3  # random exact points tried for a witness
CLEAR_TERMS = 20_000  # a failing part up to this size is cleared for its exact normal form
EXACT_TERMS = 2_000  # larger parts are screened modulo PRIMES at a point before exact evaluation
PRIMES = (2147483629, 2147483587)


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
class Loop:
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
        for r in range(n2):
            total.accumulate((Pe[r] * Ae[r]).scale(-2))
        flows = {s: R.conv(f) for s, f in self.flows.items()}
        for s, f in flows.items():
            if s not in self.estimates and f:
                d = self.total_diff(Ve, s)
                if d:
                    total.accumulate(d * f)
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
                    total.accumulate(d * flows[s])
            Vsum.accumulate(V)
        Rq = R.zero()
        for s in self.weight_states:
            f = flows.get(s)
            if f:
                d = self.total_diff(Vsum, s)
                if d:
                    Rq.accumulate(d * f)
        return total, Rq

    # -- decisions -----------------------------------------------------------------------------
    def decide(self, p: Poly) -> Decision:
        """Decide p == 0 (see the module docstring)."""
        R = self.ring
        if not p:
            return Decision(True, sp.Integer(0))
        trig = any(isinstance(x, sp.sin | sp.cos) for x in R.gens)
        small = len(p) <= MAX_SYMPY_TERMS
        functions = any(not x.is_Symbol and k not in R.bases for k, x in enumerate(R.gens))
        if functions and self._independent_value(p):
            # not zero even with sin, cos, W independent: no clearing needed to sample it
            self._powers = []
            if trig and not self.placeholders and small:
                return decide_zero(R.expr(p))  # reduced modulo sin^2 + cos^2 = 1 there
            return self._sampled(p, p, sp.Integer(1))
        if not functions:
            return self._polynomial(p)
        cleared, powers = R.clear_powers(p)
        self._powers = powers
        D = sp.Mul(*[R.bases[k] ** d for k, d in powers])
        if not cleared:
            return Decision(True, sp.Integer(0))
        if trig and not self.placeholders and len(cleared) <= MAX_SYMPY_TERMS:
            return decide_zero(R.expr(p))
        return self._sampled(p, cleared, D)

    def _independent_value(self, p: Poly) -> bool:
        """p at one random point where every generator (sin, cos, W, dW included) is an
        independent rational and each 1/b is the inverse of b there (0 also when a base
        vanishes): non-zero proves p is not the zero polynomial."""
        R = self.ring
        rng = random.Random(17)
        vals = {
            k: Fraction(rng.randint(-97, 97), rng.randint(1, 89))
            for k, x in enumerate(R.gens)
            if k not in R.bases
        }
        return self._inverses(p, vals) and _nonzero_at(R, p, vals)

    def _involved(self, cleared: Poly) -> str:
        R = self.ring
        names = sorted({str(R.gens[g]) for g in R.used(cleared)} & {str(x) for x in self.estimates})
        return ", ".join(names[:12]) + (", ..." if len(names) > 12 else "")

    def _kept(self, cleared: Poly, D: sp.Expr, value, why: str) -> Decision:
        if len(cleared) <= MAX_RESIDUAL_TERMS:
            return Decision(False, self.ring.expr(cleared) / D, value, why)
        why += f" ({len(cleared)} terms, in the estimates {self._involved(cleared)}; "
        why += "expression not kept)"
        return Decision(False, None, value, why)

    def _witness(self, p: Poly) -> sp.Rational | None:
        """p (no function generators) at up to POINTS random rational points (positive values
        for positive symbols, drawn in sorted symbol order, 1/b exact): the first non-zero
        value, or None."""
        R = self.ring
        rng = random.Random(1)
        plain = sorted((x for x in R.gens if x.is_Symbol), key=sp.default_sort_key)
        for _ in range(POINTS):
            vals = {}
            for x in plain:
                num = rng.randint(1, 20) if x.is_positive else rng.randint(-20, 20)
                vals[R.index[x]] = Fraction(num, 7 if x.is_positive else 11)
            if not self._inverses(p, vals) or not _nonzero_at(R, p, vals):
                continue
            value = R.evaluate(p, vals)
            if value:
                return _rational(value)
        return None

    def _polynomial(self, p: Poly) -> Decision:
        """p free of function generators: an exact non-zero value proves failure; the cleared
        polynomial proves zero (and is the residual's normal form when p is small)."""
        R = self.ring
        value = self._witness(p)
        if value is not None and len(p) > CLEAR_TERMS:
            why = "non-zero at a random rational point"
            why += f" ({len(p)} terms before clearing denominators, in the estimates "
            why += f"{self._involved(p)}; expression not kept)"
            return Decision(False, None, value, why)
        cleared, D = R.clear(p)
        if not cleared:
            return Decision(True, sp.Integer(0))
        why = "non-zero at a random rational point" if value else "non-zero polynomial"
        return self._kept(cleared, D, value, why)

    def _inverses(self, p: Poly, vals: dict[int, Fraction]) -> bool:
        """Values of the inverse generators 1/b from ``vals`` (False when a base vanishes)."""
        R = self.ring
        for k, b in sorted(R.base_poly.items()):
            v = R.evaluate(b, vals)
            if v == 0:
                return False
            vals[k] = 1 / v
        return True

    def _sampled(self, p: Poly, cleared: Poly, D: sp.Expr) -> Decision:
        """Exact values at random points with W = M^-1 and trig on the unit circle."""
        rng = random.Random(1)
        for _ in range(POINTS):
            value = self._value_at_point(cleared, rng)
            if value is None:
                continue
            if value != 0:
                return self._kept(cleared, D, value, "non-zero at a random rational point")
        why = (
            f"zero at {POINTS} random rational points (W = M^-1 there; exact arithmetic, parts "
            f"over {EXACT_TERMS} terms modulo a 31-bit prime) but not an identity in "
            "independent W, sin, cos: undecided (an identity only modulo W M = I, "
            "sin^2 + cos^2 = 1)"
        )
        return Decision(None, None, None, why)

    def _value_at_point(self, p: Poly, rng: random.Random) -> sp.Expr | None:
        R = self.ring
        symbols = {x for x in R.gens if x.is_Symbol}
        trig = [x for x in R.gens if isinstance(x, sp.sin | sp.cos)]
        angles: set[sp.Symbol] = set()
        for f in trig:
            angles |= f.free_symbols
        for a, _ in self.placeholders:
            symbols |= a.M.free_symbols
            for f in a.M.atoms(sp.sin, sp.cos):
                angles |= f.free_symbols
        point = Point(symbols, angles, rng)
        vals: dict[int, Fraction] = {}
        kept: set[int] = set()  # angles that also appear as plain symbols: stay symbolic
        for k, x in enumerate(R.gens):
            if x.is_Symbol:
                if x in point.values:
                    vals[k] = Fraction(int(point.values[x].p), int(point.values[x].q))
                else:
                    kept.add(k)
            elif isinstance(x, sp.sin | sp.cos):
                v = point._trig(x)
                vals[k] = Fraction(int(v.p), int(v.q))
        for a, W in self.placeholders:
            Mv = sp.Matrix(point.evaluate(a.M))
            if Mv.det() == 0:
                return None
            Wv = Mv.inv()
            dW = {qk: -Wv * sp.Matrix(point.evaluate(_diff(a.M, qk))) * Wv for qk in a.q}
            for r in range(a.n):
                for c in range(r, a.n):
                    for target, v in [(W[r, c], Wv[r, c])] + [
                        (sp.Derivative(W[r, c], qk), dW[qk][r, c]) for qk in a.q
                    ]:
                        if target in R.index:
                            vals[R.index[target]] = Fraction(int(v.p), int(v.q))
        for k, b in sorted(R.base_poly.items()):
            if R.used(b) & kept:
                return None
            v = R.evaluate(b, vals)
            if v == 0:
                return None
            vals[k] = 1 / v
        missing = [R.gens[k] for k in R.used(p) if k not in vals and k not in kept]
        if missing:
            raise ValueError(f"no exact value for {missing[0]}")
        scale = Fraction(1)
        for k, d in self._powers:
            scale *= vals[k] ** d
        if not kept:
            if not _nonzero_at(R, p, vals):
                return sp.Integer(0)
            return _rational(R.evaluate(p, vals) * scale)
        # a polynomial in the angles kept symbolic: non-zero proves non-zero at angle + 2 pi k.
        # A large one is first screened with the kept angles at random values (non-zero there
        # proves the polynomial in them non-zero; zero proves nothing and counts as zero).
        if len(p) > EXACT_TERMS:
            screen = dict(vals)
            other = random.Random(23)
            for k in kept:
                screen[k] = Fraction(other.randint(-97, 97), other.randint(1, 89))
            if not _nonzero_at(R, p, screen):
                return sp.Integer(0)
        rest: dict[int, Fraction] = {}
        for m, c in p.t.items():
            key, v = 0, Fraction(c, p.d)
            for g, e in R.exponents(m):
                if g in kept:
                    key += e << (8 * g)
                else:
                    v *= vals[g] ** e
            rest[key] = rest.get(key, 0) + v
        return R.expr(Poly.of(R, {m: c * scale for m, c in rest.items() if c}))


_DIFFS: dict[tuple[sp.ImmutableMatrix, sp.Symbol], sp.ImmutableMatrix] = {}


def _diff(M: sp.ImmutableMatrix, q: sp.Symbol) -> sp.ImmutableMatrix:
    """dM/dq, differentiated in SymEngine (cached: every point of every part of every theorem
    needs it; only its exact values at points are used)."""
    key = (M, q)
    if key not in _DIFFS:
        symbols = M.free_symbols
        v = se.Symbol(q.name)
        entries = [from_symengine(se.diff(to_symengine(e), v), symbols) for e in M]
        _DIFFS[key] = sp.ImmutableMatrix(M.rows, M.cols, entries)
    return _DIFFS[key]


def _nonzero_at(R: Ring, p: Poly, vals: dict[int, Fraction]) -> bool:
    """Whether p is non-zero at ``vals``: exactly for small p; for large p modulo the first of
    PRIMES that keeps every denominator (a non-zero residue proves it; a zero residue is taken
    as zero, which never proves anything: the caller then clears or says undecided)."""
    if len(p) <= EXACT_TERMS:
        return R.evaluate(p, vals) != 0
    for prime in PRIMES:
        v = R.evaluate_mod(p, vals, prime)
        if v is not None:
            return v != 0
    return R.evaluate(p, vals) != 0


def _rational(v: Fraction) -> sp.Rational:
    return sp.Rational(v.numerator, v.denominator)


def undecided_budget(err: BudgetExceeded) -> Decision:
    """The decision of a check whose computation went over its ring's work budget."""
    why = f"undecided: over the work budget ({budget_text(err)})"
    return Decision(None, None, None, why, {"max_work": err.budget, "reached": err.work})
