"""Matching conditions: Proposition 1 (leader to reference) and Proposition 2 (follower to leader).

Each check writes the closed loop under the ideal law with the proposition's gains and returns the
residual of "closed loop == target dynamics", multiplied through by M (torque space, equivalent
since M is invertible). Deficiency channels are checked with their ideal gain K_tau*.
"""

from __future__ import annotations

import random

import sympy as sp

from .agent import Agent
from .algebra import Decision, Point, angles_of, decide_matrix_zero, symbol_vector


def gains() -> tuple[sp.Symbol, sp.Symbol]:
    """The PD gains k_p, k_v (K_p = k_p I, K_v = k_v I), positive symbols."""
    return sp.Symbol("k_p", positive=True), sp.Symbol("k_v", positive=True)


SMALL = 2000  # count_ops of M up to which M^-1 is used explicitly


def _minv(a: Agent) -> sp.Matrix:
    """M^-1: explicit (A / d) when M is small, else a symmetric matrix of free symbols W.

    The state parts of the propositions are identities in W (they hold for any W used
    consistently in the gains), so a free W proves them without expanding a large inverse."""
    if sp.count_ops(a.M) <= SMALL:
        A, d = a.inverse()
        return A / d
    W = sp.zeros(a.n, a.n)
    for r in range(a.n):
        for c in range(r, a.n):
            W[r, c] = W[c, r] = sp.Symbol(f"Winv{a.tag}_{r}{c}", real=True)
    return W


def _deficiency(dtau: sp.Matrix, expr: sp.Matrix, agents: list[Agent]) -> Decision:
    """Decide a deficiency-channel residual; with free W symbols, exactly at random rational
    points where W is the exact inverse of M there (the identity holds by the definition of
    K_tau*, so a zero at every point is reported as holding by definition)."""
    free = [a for a in agents if sp.count_ops(a.M) > SMALL]
    if not free:
        return decide_matrix_zero(expr)
    rng = random.Random(5)
    for _ in range(3):
        symbols = set(expr.free_symbols)
        for a in free:
            symbols |= a.M.free_symbols
        point = Point(symbols, angles_of(expr), rng)
        subs = {}
        for a in free:
            Wv = sp.Matrix(point.evaluate(a.M)).inv()
            for r in range(a.n):
                for c in range(a.n):
                    subs[sp.Symbol(f"Winv{a.tag}_{min(r, c)}{max(r, c)}", real=True)] = Wv[r, c]
        value = sp.Matrix(point.evaluate(expr.xreplace(subs))).applyfunc(sp.nsimplify)
        if value != sp.zeros(*value.shape):
            return Decision(False, expr, value, "deficiency channel non-zero at a rational point")
    return Decision(
        True,
        sp.zeros(*expr.shape),
        why="deficiency channel holds by the definition of K_tau* (exact at 3 points)",
    )


def _combine(state: Decision, deficiency: Decision) -> Decision:
    if state.holds is True and deficiency.holds is True:
        why = "; ".join(w for w in (state.why, deficiency.why) if w)
        return Decision(True, sp.Integer(0), why=why)
    worst = state if state.holds is not True else deficiency
    residual = None
    if state.residual is not None and deficiency.residual is not None:
        residual = sp.Matrix.vstack(sp.Matrix(state.residual), sp.Matrix(deficiency.residual))
    return Decision(worst.holds, residual, worst.witness, worst.why)


def proposition_1(a: Agent) -> Decision:
    """tau* = -M K_p q + (-M K_v + C) qd + G + M r, K_tau* = M^-1 gives qdd = qdd_m at x = x_m.

    Residual (2n x 1): [M (qdd - qdd_m) for the r, state part; (I - M K_tau*) dtau]."""
    n = a.n
    kp, kv = gains()
    q, qd, r, dtau = (
        sp.Matrix(a.q),
        sp.Matrix(a.qd),
        symbol_vector("r", n),
        symbol_vector("Delta_tau", n),
    )
    F1, F2, D, L = -a.M * kp, -a.M * kv + a.C, a.G, a.M
    tau = F1 * q + F2 * qd + D + L * r
    K = _minv(a)
    # M qdd = tau + dtau - C qd - G; reference: qdd_m = -K_p q - K_v qd + r + K dtau.
    state = tau - a.C * qd - a.G - a.M * (-kp * q - kv * qd + r)
    deficiency = dtau - a.M * K * dtau
    return _combine(decide_matrix_zero(state), _deficiency(dtau, deficiency, [a]))


def _follower_residual(leader: Agent, follower: Agent, D: sp.Matrix) -> sp.Matrix:
    """M_j (qdd_j - qdd_i + K_p ebar + K_v ebardot) under the Proposition 2 law with D_j = D."""
    n = leader.n
    kp, kv = gains()
    qi, qdi = sp.Matrix(leader.q), sp.Matrix(leader.qd)
    qj, qdj = sp.Matrix(follower.q), sp.Matrix(follower.qd)
    tau_i = symbol_vector("tau_i", n)
    Mi_inv, Mj = _minv(leader), follower.M
    L = Mj * Mi_inv
    e, ed = qj - qi, qdj - qdi
    F1, F2 = -Mj * kp, -Mj * kv + follower.C
    F21 = sp.zeros(n, n)
    F22 = follower.C - L * leader.C
    tau = F1 * e + F2 * ed + F21 * qi + F22 * qdi + D + L * tau_i
    # M_j qdd_j = tau - C_j qd_j - G_j ; qdd_i = M_i^-1 (tau_i - C_i qd_i - G_i).
    qdd_i = Mi_inv * (tau_i - leader.C * qdi - leader.G)
    return tau - follower.C * qdj - follower.G - Mj * qdd_i + Mj * (kp * e + kv * ed)


def proposition_2(leader: Agent, follower: Agent) -> Decision:
    """Corrected Proposition 2: D_j* = G_j - M_j M_i^-1 G_i, K_tau_j* = M_i M_j^-1.

    Residual (2n x 1): the state part and (M_j^-1 - M_i^-1 K_tau_j*) dtau_j multiplied by M_j."""
    L = follower.M * _minv(leader)
    state = _follower_residual(leader, follower, follower.G - L * leader.G)
    dtau = symbol_vector("Delta_tau_j", leader.n)
    K = leader.M * _minv(follower)
    deficiency = dtau - follower.M * _minv(leader) * K * dtau
    return _combine(decide_matrix_zero(state), _deficiency(dtau, deficiency, [leader, follower]))


def proposition_2_paper_D2(leader: Agent, follower: Agent) -> Decision:
    """The paper's Proposition 2 as printed, D_2* = G_2: fails by M_j M_i^-1 G_i when G != 0."""
    return decide_matrix_zero(_follower_residual(leader, follower, follower.G))
