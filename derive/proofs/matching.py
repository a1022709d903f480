"""Matching conditions: Proposition 1 (leader to reference) and Proposition 2 (follower to leader).

Each check writes the closed loop under the ideal law with the proposition's gains and returns the
residual of "closed loop == target dynamics", multiplied through by M (torque space, equivalent
since M is invertible). Deficiency channels are checked with their ideal gain K_tau*.
"""

from __future__ import annotations

import random
from dataclasses import replace

import sympy as sp

from ..exact.algebra import (
    IDENTITY_WORK,
    Decision,
    Point,
    angles_of,
    decide_matrix_zero,
    has_symbolic_denominator,
    symbol_vector,
    tidy,
)
from ..exact.ring import BudgetExceeded, ExponentOverflow, Ring
from ..mechanics.agent import Agent


def gains() -> tuple[sp.Symbol, sp.Symbol]:
    """The PD gains k_p, k_v (K_p = k_p I, K_v = k_v I), positive symbols."""
    return sp.Symbol("k_p", positive=True), sp.Symbol("k_v", positive=True)


# count_ops of M up to which M adj(M) = det(M) I is expanded symbolically (and n <= 3: the
# adjugate of a larger q-dependent M is not worth its expansion; the channel then holds by the
# definition of K_tau*, checked exactly at points)
SMALL = 2000


def _W(a: Agent) -> sp.Matrix:
    """A symmetric matrix of free symbols standing for M^-1 of agent a.

    The state parts of the propositions are identities in W (they hold for any W used
    consistently in the law and the plant), so a free W proves them as polynomial identities
    without a (large, rational) explicit inverse; failures get exact certificates at rational
    points where W is the exact inverse of M there."""
    W = sp.zeros(a.n, a.n)
    for r in range(a.n):
        for c in range(r, a.n):
            W[r, c] = W[c, r] = sp.Symbol(f"Winv{a.tag}_{r}{c}", real=True)
    return W


def _inverse_values(agents: list[Agent], point: Point) -> dict[sp.Symbol, sp.Expr]:
    """W_a := M_a^-1 evaluated exactly at ``point`` (empty when M_a is singular there)."""
    subs: dict[sp.Symbol, sp.Expr] = {}
    for a in agents:
        Mv = sp.Matrix(point.evaluate(a.M))
        if Mv.det() == 0:
            return {}
        Wv = Mv.inv()
        for r in range(a.n):
            for c in range(a.n):
                subs[sp.Symbol(f"Winv{a.tag}_{min(r, c)}{max(r, c)}", real=True)] = Wv[r, c]
    return subs


def _explicit(expr: sp.Matrix, agents: list[Agent]) -> sp.Matrix:
    """expr with each W replaced by the explicit inverse adj(M)/det(M) and normalised, when M is
    small (n <= 2); else expr in the W symbols (W = M^-1, named in the check's reason)."""
    if any(sp.count_ops(a.M) > SMALL or a.n > 2 for a in agents):
        return expr  # the normal form of a 3x3 (or larger) explicit inverse is not worth it
    subs = {}
    for a in agents:
        A, d = a.inverse()
        W = _W(a)
        for r in range(a.n):
            for c in range(a.n):
                subs[W[r, c]] = A[r, c] / d
    return sp.Matrix(expr.shape[0], expr.shape[1], [tidy(e) for e in expr.xreplace(subs)])


def _decide_with_inverse(expr: sp.Matrix, agents: list[Agent], what: str) -> Decision:
    """Decide expr(W) == 0 for W = M^-1 of ``agents``: an identity in free W proves it; otherwise
    an exact non-zero value at a rational point with W = M^-1 there refutes it."""
    free = decide_matrix_zero(expr)
    if free.holds is True:
        return Decision(True, sp.zeros(*expr.shape), why=f"{what}: identity in a free W = M^-1")
    rng = random.Random(5)
    for _ in range(3):
        symbols = set(expr.free_symbols)
        for a in agents:
            symbols |= a.M.free_symbols
        angles = angles_of(expr).union(*(angles_of(a.M) for a in agents))
        point = Point(symbols, angles, rng)
        subs = _inverse_values(agents, point)
        if not subs:
            continue
        value = sp.Matrix(point.evaluate(expr.xreplace(subs)))
        if value != sp.zeros(*value.shape):
            return Decision(
                False, _explicit(expr, agents), value, f"{what}: non-zero at a rational point"
            )
    return Decision(
        None, expr, None, f"{what}: not an identity in a free W; zero at exact points with W = M^-1"
    )


def _rational(a: Agent) -> bool:
    return any(has_symbolic_denominator(e) for e in a.M)


def _deficiency(agents: list[Agent], factors: list[sp.Matrix]) -> Decision:
    """Decide the deficiency channel ``product == I``, ``product`` the product of ``factors``
    (M's and W's in which every W = M^-1 stands next to its own M: M_j W_i M_i W_j): proved
    from the per-agent identity M adj(M) = det(M) I when M is small (symbolic), and checked
    exactly at rational points (W the exact inverse there) in every case. The factors are
    evaluated one by one (the symbolic product is formed only as a failure's residual)."""
    n = agents[0].n
    rng = random.Random(5)
    for _ in range(3):
        symbols = set().union(*(a.M.free_symbols for a in agents))
        point = Point(symbols, set().union(*(angles_of(a.M) for a in agents)), rng)
        subs = _inverse_values(agents, point)
        if not subs:
            continue
        value = sp.eye(n)
        for f in factors:
            value = value * sp.Matrix(point.evaluate(f.xreplace(subs)))
        value -= sp.eye(n)
        if value != sp.zeros(n, n):
            why = "deficiency channel non-zero at a rational point"
            product = factors[0]
            for f in factors[1:]:
                product = product * f
            return Decision(False, product, value, why)
    if all(sp.count_ops(a.M) <= SMALL and not _rational(a) and a.n <= 3 for a in agents) or all(
        not (a.M.free_symbols & set(a.q)) for a in agents
    ):
        for a in agents:
            A, d = a.inverse()
            per_agent = decide_matrix_zero(a.M * A - d * sp.eye(n))
            if per_agent.holds is not True:
                return per_agent
        return Decision(True, sp.zeros(n, n), why="deficiency channel: M adj(M) = det(M) I proved")
    return Decision(
        True,
        sp.zeros(n, n),
        why="deficiency channel holds by the definition of K_tau* (exact at 3 points)",
    )


def _combine(state: Decision, deficiency: Decision) -> Decision:
    if state.holds is True and deficiency.holds is True:
        why = "; ".join(w for w in (state.why, deficiency.why) if w)
        return Decision(True, sp.Integer(0), why=why)
    worst = state if state.holds is not True else deficiency
    residual = None
    if state.residual is not None and deficiency.residual is not None:
        entries = list(sp.Matrix(state.residual)) + list(sp.Matrix(deficiency.residual))
        residual = sp.Matrix(entries)
    return Decision(worst.holds, residual, worst.witness, worst.why)


def proposition_1(a: Agent) -> Decision:
    """tau* = -M K_p q + (-M K_v + C) qd + G + M r, K_tau* = M^-1 gives qdd = qdd_m at x = x_m.

    Residual: one column, M (qdd - qdd_m) (state part, n) then M K_tau* - I (deficiency
    channel, n x n column-major) when either fails."""
    n = a.n
    kp, kv = gains()
    q, qd, r = sp.Matrix(a.q), sp.Matrix(a.qd), symbol_vector("r", n)
    F1, F2, D, L = -a.M * kp, -a.M * kv + a.C, a.G, a.M
    tau = F1 * q + F2 * qd + D + L * r
    # M qdd = tau + dtau - C qd - G; reference: qdd_m = -K_p q - K_v qd + r + K dtau, and the
    # deficiency channel matches when M K_tau* = I (K_tau* = W = M^-1).
    state = tau - a.C * qd - a.G - a.M * (-kp * q - kv * qd + r)
    return _combine(decide_matrix_zero(state), _deficiency([a], [a.M, _W(a)]))


def _follower_residual(leader: Agent, follower: Agent, D: sp.Matrix) -> sp.Matrix:
    """M_j (qdd_j - qdd_i + K_p ebar + K_v ebardot) under the Proposition 2 law with D_j = D."""
    n = leader.n
    kp, kv = gains()
    qi, qdi = sp.Matrix(leader.q), sp.Matrix(leader.qd)
    qj, qdj = sp.Matrix(follower.q), sp.Matrix(follower.qd)
    tau_i = symbol_vector("tau_i", n)
    Mi_inv, Mj = _W(leader), follower.M
    L = Mj * Mi_inv
    e, ed = qj - qi, qdj - qdi
    F1, F2 = -Mj * kp, -Mj * kv + follower.C
    F21 = sp.zeros(n, n)
    F22 = follower.C - L * leader.C
    tau = F1 * e + F2 * ed + F21 * qi + F22 * qdi + D + L * tau_i
    # M_j qdd_j = tau - C_j qd_j - G_j ; qdd_i = M_i^-1 (tau_i - C_i qd_i - G_i).
    qdd_i = Mi_inv * (tau_i - leader.C * qdi - leader.G)
    return tau - follower.C * qdj - follower.G - Mj * qdd_i + Mj * (kp * e + kv * ed)


def _stand_in(E: sp.MatrixBase, name: str, defs: dict[sp.Symbol, sp.Expr]) -> sp.Matrix:
    """E with each non-zero entry a fresh symbol standing for it (recorded in ``defs``)."""
    out = sp.zeros(E.rows, E.cols)
    for r in range(E.rows):
        for c in range(E.cols):
            if E[r, c] != 0:
                out[r, c] = sp.Dummy(f"{name}_{r}_{c}", real=True)
                defs[out[r, c]] = E[r, c]
    return out


def _free_W_identity(leader: Agent, follower: Agent, corrected: bool) -> bool:
    """True when the state part of Proposition 2 (``corrected``: D_j = G_j - M_j W_i G_i, else
    the paper's D_j = G_j) is an identity in a free W, proved in the exact ring with M_j, C, G
    entering the SymPy products as symbols expanded only there (:meth:`Ring.define`). False:
    not proved this way (the caller decides with the entries themselves)."""
    defs: dict[sp.Symbol, sp.Expr] = {}
    lead = replace(leader, C=_stand_in(leader.C, "Ci", defs), G=_stand_in(leader.G, "Gi", defs))
    foll = replace(follower, M=_stand_in(follower.M, "Mj", defs),
                   C=_stand_in(follower.C, "Cj", defs), G=_stand_in(follower.G, "Gj", defs))
    D = foll.G - foll.M * _W(leader) * lead.G if corrected else foll.G
    residual = _follower_residual(lead, foll, D)
    R = Ring(IDENTITY_WORK * len(residual))
    for sym, value in defs.items():
        R.define(sym, value)
    try:
        return all(R.is_zero(R.conv(e)) for e in residual)
    except (TypeError, BudgetExceeded, ExponentOverflow):
        return False


def proposition_2(leader: Agent, follower: Agent) -> Decision:
    """Corrected Proposition 2: D_j* = G_j - M_j M_i^-1 G_i, K_tau_j* = M_i M_j^-1.

    Residual (2n x 1): the state part and (M_j^-1 - M_i^-1 K_tau_j*) dtau_j multiplied by M_j."""
    factors = [follower.M, _W(leader), leader.M, _W(follower)]
    if _free_W_identity(leader, follower, corrected=True):
        why = "state part: identity in a free W = M^-1"
        return _combine(Decision(True, sp.zeros(leader.n, 1), why=why),
                        _deficiency([leader, follower], factors))
    L = follower.M * _W(leader)
    state = _follower_residual(leader, follower, follower.G - L * leader.G)
    # Deficiency channel: M_j^-1 dtau = M_i^-1 K_tau_j* dtau, i.e. M_j M_i^-1 M_i M_j^-1 = I.
    return _combine(
        _decide_with_inverse(state, [leader], "state part"),
        _deficiency([leader, follower], factors),
    )


def proposition_2_paper_D2(leader: Agent, follower: Agent) -> Decision:
    """The paper's Proposition 2 as printed, D_2* = G_2: fails by M_j M_i^-1 G_i when G != 0."""
    if _free_W_identity(leader, follower, corrected=False):
        why = "state part: identity in a free W = M^-1"
        return Decision(True, sp.zeros(leader.n, 1), why=why)
    residual = _follower_residual(leader, follower, follower.G)
    return _decide_with_inverse(residual, [leader], "state part")
