"""Lyapunov proofs of Theorems 1 and 2: Vdot + e^T Q e == 0 along the closed loop.

Everything is built from the models, not from the paper's error equations: the plant is
M qdd = tau + (injection) - C qd - G with tau = tau_ad + Delta_tau, the adaptive law (17)/(35) with
estimated entries only where the structure mask allows, the reference model (7) (or the leader's
plant for Theorem 2), and V with its state-dependent weights. Vdot is the full chain rule over
e, Theta_hat, K_hat and q (d/dt of M^-1(q) and of K_tau*(q) included). P is a general symmetric
matrix and Q := -(P A_m + A_m^T P); S = gamma I (condition (20)); Lambda = diag(lambda_k).

The residual R = Vdot + e^T Q e is split into named parts:
- ``state_dependent_weights``: the q-derivative of the weights (non-zero when M depends on q);
- ``injection``: the follower-deficiency term fed into the leader's plant (Theorem 1 with
  injection);
- ``adaptation``: what the adaptive laws leave uncancelled (e.g. a structure mask coupling through
  M^-1, Remark 7).
When M depends on q, M^-1 is kept as placeholder functions W(q) and evaluated exactly at random
rational points (W = M^-1, dW/dq_k = -W dM/dq_k W), so non-zero parts get exact certificates.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field

import sympy as sp

from .agent import Agent
from .algebra import Decision, Point, angles_of, decide_zero, symbol_vector
from .matching import gains
from .regressor import Regressor


@dataclass(frozen=True)
class TheoremResult:
    """Overall decision plus the decision of each named part of the residual."""

    decision: Decision
    parts: dict[str, Decision] = field(default_factory=dict)


def _estimate(prefix: str, mask: sp.MatrixBase) -> sp.Matrix:
    """Matrix of estimate symbols where mask == 1, zero elsewhere."""
    return sp.Matrix(
        mask.rows,
        mask.cols,
        lambda r, c: sp.Symbol(f"{prefix}_{r}_{c}", real=True) if mask[r, c] else 0,
    )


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


def _lyap_P(n2: int) -> sp.Matrix:
    P = sp.zeros(n2, n2)
    for r in range(n2):
        for c in range(r, n2):
            P[r, c] = P[c, r] = sp.Symbol(f"P_{r}_{c}", real=True)
    return P


def _reference(n: int) -> tuple[sp.Matrix, sp.Matrix]:
    kp, kv = gains()
    I, Z = sp.eye(n), sp.zeros(n, n)
    A = sp.Matrix(sp.BlockMatrix([[Z, I], [-kp * I, -kv * I]]))
    B = sp.Matrix.vstack(Z, I)
    return A, B


def _masked(X: sp.Matrix, mask: sp.MatrixBase) -> sp.Matrix:
    return X.multiply_elementwise(sp.Matrix(mask))


@dataclass
class _Loop:
    """The pieces of one Lyapunov computation, filled by the theorem builders.

    e is an expression of the state; V = e^T P e + V_w with V_w the estimate terms, whose
    weights may depend on q. ``flows`` maps every state symbol (q, qd, reference or leader state,
    estimates) to its time derivative along the closed loop.
    """

    e: sp.Matrix
    P: sp.Matrix
    A: sp.Matrix
    B: sp.Matrix
    Vw: sp.Expr = sp.Integer(0)
    flows: dict[sp.Symbol, sp.Expr] = field(default_factory=dict)
    estimates: set[sp.Symbol] = field(default_factory=set)
    weight_states: tuple[sp.Symbol, ...] = ()
    placeholders: list[tuple[Agent, sp.Matrix]] = field(default_factory=list)
    injection: list[sp.Symbol] = field(default_factory=list)

    def adaptive(
        self, prefix: str, reg: Regressor, signal: sp.Matrix, W: sp.Matrix, gamma: sp.Symbol
    ) -> sp.Matrix:
        """Estimate Theta_hat (masked), its law -gamma (B^T P e w^T) o mask and its V term;
        returns Theta_hat w (the estimate's contribution to tau_ad)."""
        Th = _estimate(prefix, reg.mask)
        w = reg.phi * signal
        rate = _masked(-gamma * self.B.T * self.P * self.e * w.T, reg.mask)
        for r in range(Th.rows):
            for c in range(Th.cols):
                if Th[r, c] != 0:
                    self.flows[Th[r, c]] = rate[r, c]
                    self.estimates.add(Th[r, c])
        Tt = Th - sp.Matrix(reg.Theta)
        self.Vw += (Tt.T * W * Tt).trace() / gamma
        return Th * w

    def residual(self) -> tuple[sp.Expr, sp.Expr]:
        """(R without the weights' q-rate part, the weights' q-rate part)."""
        Q = -(self.P * self.A + self.A.T * self.P)
        Ve = (self.e.T * self.P * self.e)[0, 0]
        R = sum(
            (sp.diff(Ve, s) * f for s, f in self.flows.items() if s not in self.estimates),
            sp.Integer(0),
        )
        R += sum((sp.diff(self.Vw, s) * self.flows[s] for s in self.estimates), sp.Integer(0))
        R += (self.e.T * Q * self.e)[0, 0]
        Rq = sum((sp.diff(self.Vw, s) * self.flows[s] for s in self.weight_states), sp.Integer(0))
        return R, Rq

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


def _split(loop: _Loop) -> TheoremResult:
    R, Rq = loop.residual()
    parts: dict[str, Decision] = {}
    parts["state_dependent_weights"] = loop.decide(Rq)
    if loop.injection:
        at_zero = {u: 0 for u in loop.injection}
        parts["injection"] = loop.decide(R - R.xreplace(at_zero))
        R = R.xreplace(at_zero)
    parts["adaptation"] = loop.decide(R)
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


def _tracking_K(loop: _Loop, K: sp.Matrix, lam: sp.Matrix, dtau: sp.Matrix) -> None:
    """K_hat_dot = Lambda B^T P e Delta_tau^T (laws (21), (39))."""
    Kdot = lam * loop.B.T * loop.P * loop.e * dtau.T
    for i in range(K.rows):
        for j in range(K.cols):
            loop.flows[K[i, j]] = Kdot[i, j]
            loop.estimates.add(K[i, j])


def _common(n: int) -> tuple[sp.Symbol, sp.Matrix, sp.Matrix]:
    gamma = sp.Symbol("gamma", positive=True)
    lam = sp.diag(*sp.symbols(f"lambda_1:{n + 1}", positive=True))
    K = sp.Matrix(n, n, lambda i, j: sp.Symbol(f"K_{i}_{j}", real=True))
    return gamma, lam, K


def _named_injection(
    result: TheoremResult, loop: _Loop, cross: sp.Expr, label: str
) -> TheoremResult:
    """If the injection part equals ``cross`` exactly, say so (it is the term the paper drops)."""
    part = result.parts.get("injection")
    if part is None or part.holds is not False or part.residual is None or loop.placeholders:
        return result  # with placeholders W(q) the equality could only be sampled, not proved
    if loop.decide(part.residual - cross).holds is not True:
        return result
    why = f"equals the cross term {label} (proved), u = the injected K_tau Delta_tau torques"
    result.parts["injection"] = Decision(False, cross, part.witness, why)
    total = result.decision
    return TheoremResult(
        Decision(False, total.residual, total.witness, total.why.replace(part.why, why)),
        result.parts,
    )


def theorem_1(a: Agent, regs: dict[str, Regressor], injection: bool = False) -> TheoremResult:
    """Leader a tracking its hedged reference copy x_m (e = x - x_m), laws (21).

    Args:
        a: the leader's dynamics.
        regs: regressors "M", "C", "G" of a (in a's symbols).
        injection: add sum_j K_tau_j Delta_tau_j (a free vector u) to the leader's plant (eq. 8).
    """
    n = a.n
    kp, kv = gains()
    gamma, lam, K = _common(n)
    A, B = _reference(n)
    q, qd, r, dtau = (
        sp.Matrix(a.q),
        sp.Matrix(a.qd),
        symbol_vector("r", n),
        symbol_vector("Delta_tau", n),
    )
    qm, qdm = symbol_vector("q_m", n), symbol_vector("qdot_m", n)
    e = sp.Matrix.vstack(q - qm, qd - qdm)
    loop = _Loop(e, _lyap_P(2 * n), A, B)
    W, explicit = _inverse(a, "Minv")
    if not explicit:
        loop.placeholders.append((a, W))
    acc = -kp * q - kv * qd + r
    tau_ad = loop.adaptive("ThetaM", regs["M"], acc, W, gamma)
    tau_ad += loop.adaptive("ThetaC", regs["C"], qd, W, gamma)
    tau_ad += loop.adaptive("ThetaG", regs["G"], sp.Matrix([1]), W, gamma)
    u = symbol_vector("u", n) if injection else sp.zeros(n, 1)
    loop.injection = list(u) if injection else []
    qdd = W * (tau_ad + dtau + u - a.C * qd - a.G)
    qdd_m = -kp * qm - kv * qdm + r + K * dtau
    _tracking_K(loop, K, lam, dtau)
    Kt = K - W
    loop.Vw += (Kt.T * lam.inv() * Kt).trace()
    for syms, rates in ((q, qd), (qd, qdd), (qm, qdm), (qdm, qdd_m)):
        loop.flows.update(zip(syms, rates, strict=True))
    loop.weight_states = a.q
    cross = 2 * (e.T * loop.P * B * W * u)[0, 0]
    return _named_injection(_split(loop), loop, cross, "2 e^T P B_m M^-1 u")


def theorem_2(
    leader: Agent, follower: Agent, regs: dict[str, Regressor], siblings: bool = False
) -> TheoremResult:
    """Follower j tracking leader i (e = x_j - x_i), law (35) with the corrected gravity term, laws
    (39), the follower's deficiency K_tau_j Delta_tau_j fed into the leader's plant (eq. 8).

    Args:
        regs: "M", "C", "G" in the follower's symbols; "M2M1", "M2M1C1", "M2M1G1" in both.
        siblings: the leader has further followers whose injections (a free vector u) also enter
            its plant, as in a tree where a node has several children.
    """
    n = leader.n
    kp, kv = gains()
    gamma, lam, K = _common(n)
    A, B = _reference(n)
    qi, qdi = sp.Matrix(leader.q), sp.Matrix(leader.qd)
    qj, qdj = sp.Matrix(follower.q), sp.Matrix(follower.qd)
    e = sp.Matrix.vstack(qj - qi, qdj - qdi)
    loop = _Loop(e, _lyap_P(2 * n), A, B)
    Wi, explicit_i = _inverse(leader, "Minv_i")
    Wj, explicit_j = _inverse(follower, "Minv_j")
    if not explicit_i:
        loop.placeholders.append((leader, Wi))
    if not explicit_j:
        loop.placeholders.append((follower, Wj))
    tau_i, dtau = symbol_vector("tau_i", n), symbol_vector("Delta_tau_j", n)
    ebar, ebard = e[:n, :], e[n:, :]
    one = sp.Matrix([1])
    tau_ad = loop.adaptive("ThetaM", regs["M"], -(kp * ebar + kv * ebard), Wj, gamma)
    tau_ad += loop.adaptive("ThetaC", regs["C"], qdj, Wj, gamma)
    tau_ad += loop.adaptive("ThetaL", regs["M2M1"], tau_i, Wj, gamma)
    tau_ad += loop.adaptive("ThetaMC", regs["M2M1C1"], -qdi, Wj, gamma)
    tau_ad += loop.adaptive("ThetaG", regs["G"], one, Wj, gamma)
    tau_ad += loop.adaptive("ThetaMG", regs["M2M1G1"], -one, Wj, gamma)
    qdd_j = Wj * (tau_ad + dtau - follower.C * qdj - follower.G)
    u = symbol_vector("u", n) if siblings else sp.zeros(n, 1)
    loop.injection = list(u) if siblings else []
    qdd_i = Wi * (tau_i + K * dtau + u - leader.C * qdi - leader.G)
    _tracking_K(loop, K, lam, dtau)
    Kt = K - leader.M * Wj
    loop.Vw += (Kt.T * Wi * lam.inv() * Kt).trace()
    for syms, rates in ((qi, qdi), (qdi, qdd_i), (qj, qdj), (qdj, qdd_j)):
        loop.flows.update(zip(syms, rates, strict=True))
    loop.weight_states = leader.q + follower.q
    cross = -2 * (e.T * loop.P * B * Wi * u)[0, 0]
    return _named_injection(_split(loop), loop, cross, "-2 e^T P B_m M_i^-1 u")


def theorem_2_weights(follower: Agent, reg_M: Regressor) -> TheoremResult:
    """Theorem 2's state-dependent-weight part from the follower's Theta_M block alone.

    Used when the cross-agent regressors are unavailable, so the full V cannot be formed. The
    Theta_M block contributes tr(Theta~^T S^-1 d/dt(M_j^-1) Theta~); its part quadratic in the
    Theta_M estimates appears in no other term of Vdot + e^T Q e (every other block has its own
    estimates, and the e-terms and adaptation terms are linear in them), so if it is non-zero the
    theorem's identity fails whatever the rest of V is.
    """
    gamma = sp.Symbol("gamma", positive=True)
    n = follower.n
    loop = _Loop(sp.zeros(2 * n, 1), _lyap_P(2 * n), *_reference(n))
    Wj, explicit = _inverse(follower, "Minv_j")
    if not explicit:
        loop.placeholders.append((follower, Wj))
    loop.adaptive("ThetaM", reg_M, sp.zeros(n, 1), Wj, gamma)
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
