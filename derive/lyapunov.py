"""Lyapunov proofs of Theorems 1 and 2: Vdot + e^T Q e == 0 along the closed loop.

The closed loop is :mod:`derive.closedloop` (the same expressions the code generator compiles):
the plant M qdd = tau + (injection) - C qd - G with tau = tau_ad + Delta_tau, the adaptive law
(17)/(35) with the estimate structure's mask (:mod:`derive.structure`), the adaptive laws
(21)/(39), the reference model (7) (or the leader's plant for Theorem 2). Delta_tau is a free
symbol (the actuator is not smooth; every value is covered). V adds its state-dependent weights.
Vdot is the full chain rule over e, Theta_hat, K_hat and q (d/dt of M^-1(q) and of K_tau*(q)
included). P is a general symmetric matrix and Q := -(P A_m + A_m^T P); S = gamma I (condition
(20)); Lambda = diag(lambda_k).

The residual R = Vdot + e^T Q e is split into named parts:
- ``state_dependent_weights``: the q-derivative of the weights (non-zero when M depends on q);
- ``injection``: the follower-deficiency term fed into the leader's plant (Theorem 1 with
  injection);
- ``adaptation``: what the adaptive laws leave uncancelled (e.g. a structure mask coupling through
  M^-1, Remark 7).
When M depends on q, M^-1 is kept as placeholder functions W(q) and evaluated exactly at random
rational points (W = M^-1, dW/dq_k = -W dM/dq_k W), so non-zero parts get exact certificates.
Every theorem takes the estimate structure ("full", "masked") or explicit masks per block.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field

import sympy as sp
from sympy import QQ
from sympy.polys.rings import PolyElement, ring

from . import closedloop as cl
from . import structure as st
from .agent import Agent
from .algebra import Decision, Point, angles_of, decide_zero, symbol_vector
from .regressor import Regressor

Masks = dict[str, sp.MatrixBase]
MAX_RESIDUAL_TERMS = 400  # failing parts with more terms keep no expression (witness and why)


@dataclass(frozen=True)
class TheoremResult:
    """Overall decision plus the decision of each named part of the residual."""

    decision: Decision
    parts: dict[str, Decision] = field(default_factory=dict)


def _inverse(a: Agent, name: str) -> tuple[sp.Matrix, bool]:
    """M^-1 of agent a: explicit when M is constant, else symmetric placeholders W(q)."""
    if not (a.M.free_symbols & set(a.q)):
        A, d = a.inverse()
        return sp.Matrix(A / d), True
    n = a.n
    W = sp.zeros(n, n)
    for r in range(n):
        for c in range(r, n):
            W[r, c] = W[c, r] = sp.Function(f"{name}_{r}{c}")(*a.q)
    return W, False


def _masks(structure: str | Masks, regs: dict[str, Regressor], blocks: tuple, n: int) -> Masks:
    """Masks of a structure name (checked) or the given masks as they are."""
    if isinstance(structure, str):
        return st.masks(st.check(structure), regs, blocks, n)
    return structure


class _Ring:
    """Exact polynomial arithmetic for identities whose denominators are non-zero constants.

    Every symbol is a generator over QQ; each applied function (sin q, ...) is one more generator
    (the expressions are never differentiated through it), and each denominator base b (J_x,
    det M, gamma, lambda_k: positive by assumption) gets a generator b' standing for 1/b. A
    polynomial p is zero as a function iff its cleared form, b^K p with b' b = 1 substituted
    (K the degree of p in b'), is the zero polynomial (b != 0), which :meth:`is_zero` checks.
    """

    def __init__(self, pieces: list[sp.Expr], extra: set[sp.Symbol]) -> None:
        funcs = set().union(*(sp.sympify(x).atoms(sp.Function) for x in pieces))
        self.subs: dict[sp.Expr, sp.Expr] = {
            f: sp.Dummy(f"f{k}") for k, f in enumerate(sorted(funcs, key=sp.default_sort_key))
        }
        bases: set[sp.Expr] = set()
        for x in pieces:
            for p in sp.sympify(x).xreplace(self.subs).atoms(sp.Pow):
                if p.exp.is_Integer and p.exp < 0:
                    bases.add(p.base)
        ordered = sorted(bases, key=sp.default_sort_key)
        self.inverse = {b: sp.Dummy(f"inv{k}") for k, b in enumerate(ordered)}
        symbols = set(extra) | set(self.subs.values()) | set(self.inverse.values())
        for x in pieces:
            symbols |= sp.sympify(x).xreplace(self.subs).free_symbols
        for b in bases:
            symbols |= b.free_symbols
        self.order = sorted(symbols, key=sp.default_sort_key)
        self.R = ring(self.order, QQ)[0]
        self._index = {g: k for k, g in enumerate(self.order)}
        self._bases = [(self._index[d], self.R.from_expr(b)) for b, d in self.inverse.items()]
        self.back = {d: f for f, d in self.subs.items()}
        self.back.update({d: 1 / b for b, d in self.inverse.items()})
        self._inverse_of = {d: b for b, d in self.inverse.items()}

    def conv(self, x: sp.Expr) -> PolyElement:
        """SymPy expression -> ring element (functions and inverses replaced)."""
        x = sp.sympify(x).xreplace(self.subs)
        pows = {
            p: self.inverse[p.base] ** (-p.exp)
            for p in x.atoms(sp.Pow)
            if p.exp.is_Integer and p.exp < 0
        }
        return self.R.from_expr(x.xreplace(pows) if pows else x)

    def has(self, s: sp.Symbol) -> bool:
        return s in self._index

    def index(self, s: sp.Symbol) -> int:
        return self._index[s]

    def gen(self, s: sp.Symbol) -> PolyElement:
        return self.R.gens[self._index[s]]

    def clear(self, p: PolyElement) -> tuple[PolyElement, sp.Expr]:
        """(c, D) with p = c / D as functions: c free of the inverse generators (a canonical
        polynomial), D the product of the bases' powers (non-zero)."""
        D = sp.Integer(1)
        for (k, b), base in zip(self._bases, self.inverse, strict=True):
            if not p:
                break
            degree = max(m[k] for m in p)
            if degree == 0:
                continue
            groups: dict[int, dict] = {}
            for m, c in p.items():
                stripped = m[:k] + (0,) + m[k + 1 :]
                groups.setdefault(m[k], {})[stripped] = c
            p = sum(
                (self.R.from_dict(g) * b ** (degree - d) for d, g in groups.items()), self.R.zero
            )
            D *= base**degree
        return p, D

    def is_zero(self, p: PolyElement) -> bool:
        """p == 0 as a function (denominators cleared, see the class docstring)."""
        return not self.clear(p)[0]

    def evaluate(self, p: PolyElement, rng: random.Random) -> sp.Rational:
        """p at a random rational point (positive values for positive symbols), with each
        inverse generator at 1 / b; 0 also when a base b vanishes there (retry)."""
        values = {}
        for g in self.order:
            if g in self.back:
                continue
            values[g] = (
                sp.Rational(rng.randint(1, 20), 7)
                if g.is_positive
                else sp.Rational(rng.randint(-20, 20), 11)
            )
        point = []
        for g in self.order:
            if g in self.back and g not in self._inverse_of:
                return sp.Integer(0)  # an applied function: not evaluated here
            if g in self._inverse_of:
                b = self._inverse_of[g].xreplace(values)
                if b == 0:
                    return sp.Integer(0)
                point.append(QQ.convert(1 / b))
            else:
                point.append(QQ.convert(values[g]))
        return sp.Rational(QQ.to_sympy(p(*point)))

    def expr(self, p: PolyElement) -> sp.Expr:
        """The SymPy expression of p (functions and 1/b restored)."""
        return p.as_expr().xreplace(self.back)


@dataclass
class _Loop:
    """The pieces of one Lyapunov computation, filled by the theorem builders.

    e is an expression of the state; V = e^T P e + V_w with V_w the estimate terms (one per
    block, each with the estimate symbols it holds; no other estimate enters it), whose weights
    may depend on q. ``flows`` maps every state symbol (q, qd, reference or leader state,
    estimates) to its time derivative along the closed loop.
    """

    e: sp.Matrix
    P: sp.Matrix
    A: sp.Matrix
    Vw: list[tuple[sp.Expr, list[sp.Symbol]]] = field(default_factory=list)
    flows: dict[sp.Symbol, sp.Expr] = field(default_factory=dict)
    estimates: set[sp.Symbol] = field(default_factory=set)
    weight_states: tuple[sp.Symbol, ...] = ()
    placeholders: list[tuple[Agent, sp.Matrix]] = field(default_factory=list)
    injection: list[sp.Symbol] = field(default_factory=list)
    ring: _Ring | None = None  # set by ring_residual

    def _term(self, V: sp.Expr, symbols: list[sp.Symbol], rates: list[sp.Expr]) -> None:
        for sym, rate in zip(symbols, rates, strict=True):
            self.flows[sym] = rate
            self.estimates.add(sym)
        self.Vw.append((V, symbols))

    def blocks(self, law: cl.Law, s: sp.Matrix, gamma: sp.Expr, W: sp.Matrix) -> None:
        """Every block's adapted entries with their rates (21)/(39), and its V term
        tr(Theta~^T S^-1 W Theta~), Theta~ = Theta_hat o mask - Theta*."""
        for b, rate in zip(law.blocks, law.theta_rates(s, gamma).values(), strict=True):
            adapted = b.adapted()
            Tt = b.used - b.Theta_star
            V = (Tt.T * W * Tt).trace() / gamma
            self._term(V, [x for x, _, _ in adapted], [rate[r, c] for _, r, c in adapted])

    def K(self, law: cl.Law, Kdot: sp.Matrix, K_star: sp.Matrix, weight: sp.Matrix) -> None:
        """K_tau's rate and its V term tr(K~^T weight K~), K~ = K - K*."""
        Kt = law.K - K_star
        self._term((Kt.T * weight * Kt).trace(), list(law.K), list(Kdot))

    def residual(self) -> tuple[sp.Expr, sp.Expr]:
        """(R without the weights' q-rate part, the weights' q-rate part)."""
        Q = -(self.P * self.A + self.A.T * self.P)
        Ve = (self.e.T * self.P * self.e)[0, 0]
        terms = [sp.diff(Ve, s) * f for s, f in self.flows.items() if s not in self.estimates]
        terms += [sp.diff(V, s) * self.flows[s] for V, syms in self.Vw for s in syms]
        terms.append((self.e.T * Q * self.e)[0, 0])
        Vw = sp.Add(*[V for V, _ in self.Vw])
        Rq = sp.Add(*[sp.diff(Vw, s) * self.flows[s] for s in self.weight_states])
        return sp.Add(*terms), Rq

    def ring_residual(self) -> tuple[PolyElement, PolyElement, tuple] | None:
        """(R, Rq, injection generator indices) as :meth:`residual`, computed exactly in a
        polynomial ring over QQ (:class:`_Ring`), where the chain rule and the cancellation are
        fast. None when the weights hold applied functions (placeholders W(q), trig): then only
        :meth:`residual` applies."""
        Vw = [V for V, _ in self.Vw]
        if self.placeholders or any(V.atoms(sp.Function) for V in Vw):
            return None
        K = _Ring([*self.e, *self.P, *self.A, *self.flows.values(), *Vw], set(self.flows))
        self.ring = K
        e = [K.conv(x) for x in self.e]
        n2 = self.P.rows
        P = [[K.conv(self.P[r, c]) for c in range(n2)] for r in range(n2)]
        A = [[K.conv(self.A[r, c]) for c in range(n2)] for r in range(n2)]
        zero = K.R.zero
        Pe = [sum((P[r][c] * e[c] for c in range(n2)), zero) for r in range(n2)]
        Ve = sum((e[r] * Pe[r] for r in range(n2)), zero)
        Ae = [sum((A[r][c] * e[c] for c in range(n2)), zero) for r in range(n2)]
        total = -2 * sum((Pe[r] * Ae[r] for r in range(n2)), zero)  # e^T Q e = -2 e^T P A e
        flows = {s: K.conv(f) for s, f in self.flows.items()}
        for s, f in flows.items():
            if s not in self.estimates:
                total += Ve.diff(K.gen(s)) * f
        Vr = [(K.conv(V), syms) for V, syms in self.Vw]
        for V, syms in Vr:
            for s in syms:
                total += V.diff(K.gen(s)) * flows[s]
        Vsum = sum((V for V, _ in Vr), zero)
        Rq = sum((Vsum.diff(K.gen(s)) * flows[s] for s in self.weight_states if K.has(s)), zero)
        return total, Rq, tuple(K.index(u) for u in self.injection if K.has(u))

    def ring_decide(self, p: PolyElement) -> Decision:
        """p == 0 decided in the ring; a non-zero p is converted back and decided exactly (for
        its normal form and a witness at a random rational point)."""
        assert self.ring is not None
        if self.ring.is_zero(p):
            return Decision(True, sp.Integer(0))
        K = self.ring
        if K.subs:  # sin, cos as independent generators: non-zero is not yet a proof
            return decide_zero(K.expr(p))
        cleared, D = K.clear(p)
        rng = random.Random(1)
        value = None
        for _ in range(3):
            value = K.evaluate(p, rng)
            if value:
                break
        why = "non-zero at a random rational point" if value else "non-zero polynomial"
        involved = sorted(
            {str(K.order[k]) for m in cleared for k, d in enumerate(m) if d}
            & {str(x) for x in self.estimates}
        )
        shown = ", ".join(involved[:12]) + (", ..." if len(involved) > 12 else "")
        if len(cleared) <= MAX_RESIDUAL_TERMS:
            return Decision(False, K.expr(cleared) / D, value or None, why)
        why += f" ({len(cleared)} terms, in the estimates {shown}; expression not kept)"
        return Decision(False, None, value or None, why)

    def decide(self, expr: sp.Expr) -> Decision:
        if not self.placeholders:
            return decide_zero(expr)
        agents = [a for a, _ in self.placeholders]

        def evaluate(rng: random.Random) -> sp.Expr:
            symbols = set(expr.free_symbols)
            angles = angles_of(expr)
            for a in agents:
                symbols |= a.M.free_symbols
                angles |= angles_of(a.M)
            point = Point(symbols, angles, rng)
            derivs: dict[sp.Expr, sp.Expr] = {}
            funcs: dict[sp.Expr, sp.Expr] = {}
            for a, W in self.placeholders:
                Wv = sp.Matrix(point.evaluate(a.M)).inv()
                for qk in a.q:
                    dW = -Wv * sp.Matrix(point.evaluate(a.M.diff(qk))) * Wv
                    for r in range(a.n):
                        for c in range(a.n):
                            derivs[sp.Derivative(W[r, c], qk)] = dW[r, c]
                for r in range(a.n):
                    for c in range(a.n):
                        funcs[W[r, c]] = Wv[r, c]
            return point.evaluate(expr.xreplace(derivs).xreplace(funcs))

        return decide_zero(expr, evaluate, symbolic=False)


def _parts(loop: _Loop, cross: sp.Expr) -> tuple[dict[str, Decision], bool | None]:
    """Named parts of the residual and whether the injection part equals ``cross`` exactly
    (None: not decided, e.g. with placeholders W(q), where it could only be sampled)."""
    fast = loop.ring_residual()
    parts: dict[str, Decision] = {}
    named: bool | None = None
    if fast is not None:
        R, Rq, inj = fast
        parts["state_dependent_weights"] = loop.ring_decide(Rq)
        if loop.injection:
            Ru = R.ring.from_dict({m: c for m, c in R.items() if any(m[k] for k in inj)})
            parts["injection"] = loop.ring_decide(Ru)
            assert loop.ring is not None
            named = loop.ring.is_zero(Ru - loop.ring.conv(cross))
            R = R - Ru
        parts["adaptation"] = loop.ring_decide(R)
        return parts, named
    R, Rq = loop.residual()
    parts["state_dependent_weights"] = loop.decide(Rq)
    if loop.injection:
        at_zero = {u: 0 for u in loop.injection}
        parts["injection"] = loop.decide(R - R.xreplace(at_zero))
        R = R.xreplace(at_zero)
    parts["adaptation"] = loop.decide(R)
    return parts, named


def _combine(parts: dict[str, Decision]) -> TheoremResult:
    states = [d.holds for d in parts.values()]
    holds: bool | None = False if False in states else (None if None in states else True)
    failing = [k for k, d in parts.items() if d.holds is not True]
    if holds is True:
        total = Decision(True, sp.Integer(0))
    else:
        residual = sp.Add(*[parts[k].residual for k in failing if parts[k].residual is not None])
        why = "; ".join(f"{k}: {parts[k].why}" for k in failing)
        total = Decision(holds, residual, parts[failing[0]].witness, why)
    return TheoremResult(total, parts)


def _pair(loop: _Loop, cross: sp.Expr, label: str) -> tuple[TheoremResult, TheoremResult]:
    """(without injection, with injection) from one computation with the free injection u: u
    enters only additively through the plant, so the theorem without it is exactly the part of
    the residual free of u (the ``state_dependent_weights`` and ``adaptation`` parts)."""
    parts, named = _parts(loop, cross)
    plain = _combine({k: v for k, v in parts.items() if k != "injection"})
    injected = _combine(parts)
    part = parts["injection"]
    if named and part.holds is False:
        why = f"equals the cross term {label} (proved), u = the injected K_tau Delta_tau torques"
        parts["injection"] = Decision(False, cross, part.witness, why)
        total = injected.decision
        injected = TheoremResult(
            Decision(False, total.residual, total.witness, total.why.replace(part.why, why)),
            parts,
        )
    return plain, injected


def _leader_loop(
    a: Agent, regs: dict[str, Regressor], structure: str | Masks
) -> tuple[_Loop, sp.Expr]:
    """Theorem 1's loop with a free injection u into the leader's plant, and the cross term."""
    n = a.n
    g = cl.Gains.symbols(n)
    law = cl.leader(a, regs, _masks(structure, regs, cl.LEADER_BLOCKS, n), g)
    P = cl.general_P(n)
    A, B = cl.reference_matrices(n, g.kp, g.kv)
    loop = _Loop(law.e, P, A)
    W, explicit = _inverse(a, "Minv")
    if not explicit:
        loop.placeholders.append((a, W))
    dtau, u = symbol_vector("Delta_tau", n), symbol_vector("u", n)
    loop.injection = list(u)
    s = law.s(P)
    loop.blocks(law, s, g.gamma, W)
    loop.K(law, law.K_rate(s, g, dtau), W, g.Lambda.inv())
    qdd = cl.plant_acceleration(W, a, law.tau_ad + dtau, u)
    i = law.inputs
    dqm, dqdm = cl.reference_rates(i["qm"], i["qdm"], i["r"], law.hedge(dtau), g)
    for syms, rates in ((i["q"], i["qd"]), (i["qd"], qdd), (i["qm"], dqm), (i["qdm"], dqdm)):
        loop.flows.update(zip(syms, rates, strict=True))
    loop.weight_states = a.q
    return loop, 2 * (law.e.T * P * B * W * u)[0, 0]


def theorem_1_pair(
    a: Agent, regs: dict[str, Regressor], structure: str | Masks = st.DEFAULT
) -> tuple[TheoremResult, TheoremResult]:
    """(Theorem 1, Theorem 1 with the injection of eq. (8)) from one computation.

    Leader a tracks its hedged reference copy x_m (e = x - x_m) under laws (21).

    Args:
        a: the leader's dynamics.
        regs: regressors "M", "C", "G" of a (in a's symbols).
        structure: estimate structure name (:data:`derive.structure.STRUCTURES`) or explicit
            0/1 masks per block key "M", "C", "G".

    Raises:
        UnknownStructureError: unknown structure name.
    """
    loop, cross = _leader_loop(a, regs, structure)
    return _pair(loop, cross, "2 e^T P B_m M^-1 u")


def theorem_1(
    a: Agent,
    regs: dict[str, Regressor],
    structure: str | Masks = st.DEFAULT,
    injection: bool = False,
) -> TheoremResult:
    """Theorem 1 (see :func:`theorem_1_pair`); ``injection``: add sum_j K_tau_j Delta_tau_j (a
    free vector u) to the leader's plant (eq. 8)."""
    return theorem_1_pair(a, regs, structure)[1 if injection else 0]


def _follower_loop(
    leader: Agent, follower: Agent, regs: dict[str, Regressor], structure: str | Masks
) -> tuple[_Loop, sp.Expr]:
    """Theorem 2's loop with a free sibling injection u into the leader's plant, and the cross
    term."""
    n = leader.n
    g = cl.Gains.symbols(n)
    law = cl.follower(leader, follower, regs, _masks(structure, regs, cl.FOLLOWER_BLOCKS, n), g)
    P = cl.general_P(n)
    A, B = cl.reference_matrices(n, g.kp, g.kv)
    loop = _Loop(law.e, P, A)
    Wi, explicit_i = _inverse(leader, "Minv_i")
    Wj, explicit_j = _inverse(follower, "Minv_j")
    if not explicit_i:
        loop.placeholders.append((leader, Wi))
    if not explicit_j:
        loop.placeholders.append((follower, Wj))
    dtau, u = symbol_vector("Delta_tau_j", n), symbol_vector("u", n)
    loop.injection = list(u)
    s = law.s(P)
    loop.blocks(law, s, g.gamma, Wj)
    loop.K(law, law.K_rate(s, g, dtau), leader.M * Wj, Wi * g.Lambda.inv())
    i = law.inputs
    qdd_j = cl.plant_acceleration(Wj, follower, law.tau_ad + dtau)
    qdd_i = cl.plant_acceleration(Wi, leader, i["tau_i"], law.hedge(dtau) + u)
    for syms, rates in (
        (i["q_i"], i["qd_i"]),
        (i["qd_i"], qdd_i),
        (i["q"], i["qd"]),
        (i["qd"], qdd_j),
    ):
        loop.flows.update(zip(syms, rates, strict=True))
    loop.weight_states = leader.q + follower.q
    return loop, -2 * (law.e.T * P * B * Wi * u)[0, 0]


def theorem_2_pair(
    leader: Agent,
    follower: Agent,
    regs: dict[str, Regressor],
    structure: str | Masks = st.DEFAULT,
) -> tuple[TheoremResult, TheoremResult]:
    """(Theorem 2, Theorem 2 with sibling injections) from one computation.

    Follower j tracks leader i (e = x_j - x_i) under law (35) with the corrected gravity term and
    laws (39); the follower's deficiency K_tau_j Delta_tau_j is fed into the leader's plant
    (eq. 8). With siblings the leader has further followers whose injections (a free vector u)
    also enter its plant, as in a tree where a node has several children.

    Args:
        regs: "M", "C", "G" in the follower's symbols; "M2M1", "M2M1C1", "M2M1G1" in both.
        structure: estimate structure name or explicit masks per block key (FOLLOWER_BLOCKS).

    Raises:
        UnknownStructureError: unknown structure name.
    """
    loop, cross = _follower_loop(leader, follower, regs, structure)
    return _pair(loop, cross, "-2 e^T P B_m M_i^-1 u")


def theorem_2(
    leader: Agent,
    follower: Agent,
    regs: dict[str, Regressor],
    structure: str | Masks = st.DEFAULT,
    siblings: bool = False,
) -> TheoremResult:
    """Theorem 2 (see :func:`theorem_2_pair`); ``siblings``: with the siblings' injections."""
    return theorem_2_pair(leader, follower, regs, structure)[1 if siblings else 0]


def theorem_2_weights(
    follower: Agent, reg_M: Regressor, structure: str | Masks = st.DEFAULT
) -> TheoremResult:
    """Theorem 2's state-dependent-weight part from the follower's Theta_M block alone.

    Used when the cross-agent regressors are unavailable, so the full V cannot be formed. The
    Theta_M block contributes tr(Theta~^T S^-1 d/dt(M_j^-1) Theta~); its part quadratic in the
    Theta_M estimates appears in no other term of Vdot + e^T Q e (every other block has its own
    estimates, and the e-terms and adaptation terms are linear in them), so if it is non-zero the
    theorem's identity fails whatever the rest of V is.

    Args:
        structure: structure name or {"M": mask}.
    """
    n = follower.n
    g = cl.Gains.symbols(n)
    masks = _masks(structure, {"M": reg_M}, (("M", "M"),), n)
    b = cl.block("M", reg_M, sp.zeros(reg_M.phi.cols, 1), masks["M"], n)
    law = cl.Law("follower", n, (b,), sp.zeros(2 * n, 1), cl.K_symbols(n))
    A, _ = cl.reference_matrices(n, g.kp, g.kv)
    loop = _Loop(law.e, cl.general_P(n), A)
    Wj, explicit = _inverse(follower, "Minv_j")
    if not explicit:
        loop.placeholders.append((follower, Wj))
    loop.blocks(law, law.s(loop.P), g.gamma, Wj)
    loop.flows.update(zip(follower.q, follower.qd, strict=True))
    loop.weight_states = follower.q
    _, Rq = loop.residual()
    # Keep the part quadratic in the Theta_M estimates: every other term of Vdot + e^T Q e is at
    # most linear in them (e-terms and adaptation terms) or does not contain them (other blocks).
    zero = {s: 0 for s in loop.estimates}
    flip = {s: -s for s in loop.estimates}
    Rq = (Rq + Rq.xreplace(flip)) / 2 - Rq.xreplace(zero)
    part = loop.decide(Rq)
    if part.holds is not False:
        return TheoremResult(
            Decision(None, None, why="not formed: cross-agent regressors unavailable"),
            {"state_dependent_weights": part},
        )
    why = (
        "state_dependent_weights: the follower's Theta_M weight term "
        "tr(Theta~^T S^-1 d/dt(M_j^-1) Theta~) is non-zero in the Theta_M estimates at a random "
        "rational point (no other term holds them quadratically); the rest of Vdot was not formed "
        "(cross-agent regressors unavailable)"
    )
    return TheoremResult(
        Decision(False, part.residual, part.witness, why), {"state_dependent_weights": part}
    )
