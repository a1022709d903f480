"""Lyapunov proofs of Theorems 1 and 2: Vdot + e^T Q e == 0 along the closed loop.

The closed loop is :mod:`derive.proofs.closedloop` (the same expressions the code generator
compiles): the plant M qdd = tau + (injection) - C qd - G with tau = tau_ad + Delta_tau, the
adaptive law (17)/(35) with the estimate structure's mask (:mod:`derive.regressors.structure`), the
adaptive laws (21)/(39), the reference model (7) (or the leader's plant for Theorem 2). Delta_tau is
a free symbol (the actuator is not smooth; every value is covered). V adds its state-dependent
weights. Vdot is the full chain rule over e, Theta_hat, K_hat and q (d/dt of M^-1(q) and of
K_tau*(q) included). P is a general symmetric matrix and Q := -(P A_m + A_m^T P); S = gamma I
(condition (20)); Lambda = diag(lambda_k) with n gains or one (the system's form,
:mod:`derive.mechanics.gain_form`).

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

from dataclasses import dataclass, field, replace

import sympy as sp

from ..exact.algebra import Decision, symbol_vector
from ..exact.ring import BudgetExceeded, Poly
from ..mechanics import gain_form
from ..mechanics.agent import Agent
from ..regressors import structure as st
from ..regressors.regressor import Regressor
from . import closedloop as cl
from .certificate import Loop, undecided_budget

Masks = dict[str, sp.MatrixBase]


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


STAND_INS = True  # False: the closed loop holds the entries themselves (tests compare both)


def _stand_in(loop: Loop, E: sp.MatrixBase, name: str) -> sp.Matrix:
    """E with each non-zero entry replaced by a fresh symbol that the loop's ring converts to
    that entry (:meth:`derive.exact.ring.Ring.define`): the closed loop's SymPy products then handle
    symbols only, and the large (rational) entries are multiplied out once, exactly, in the
    ring. The residual is the same polynomial."""
    if not STAND_INS:
        return sp.Matrix(E)
    out = sp.zeros(E.rows, E.cols)
    for r in range(E.rows):
        for c in range(E.cols):
            if E[r, c] != 0:
                out[r, c] = sp.Dummy(f"{name}_{r}_{c}", real=True)
                loop.ring.define(out[r, c], E[r, c])
    return out


def _stand_ins(
    loop: Loop, agents: list[Agent], regs: dict[str, Regressor]
) -> tuple[list[Agent], dict[str, Regressor]]:
    """Copies of ``agents`` with stand-in C and G, and of ``regs`` with stand-in phi (M, and
    every agent kept for M^-1, unchanged)."""
    out = [replace(a, C=_stand_in(loop, a.C, f"C{a.tag}"), G=_stand_in(loop, a.G, f"G{a.tag}"))
           for a in agents]
    sym = {k: r if r.phi is None else replace(r, phi=_stand_in(loop, r.phi, f"phi_{k}"))
           for k, r in regs.items()}
    return out, sym


def _masks(structure: str | Masks, regs: dict[str, Regressor], blocks: tuple, n: int) -> Masks:
    """Masks of a structure name (checked) or the given masks as they are."""
    if isinstance(structure, str):
        return st.masks(st.check(structure), regs, blocks, n)
    return structure


def _blocks(loop: Loop, law: cl.Law, s: sp.Matrix, gamma: sp.Expr, W: sp.Matrix) -> None:
    """Every block's adapted entries with their rates (21)/(39), and its V term
    tr(Theta~^T S^-1 W Theta~), Theta~ = Theta_hat o mask - Theta*, S = gamma I."""
    for b, rate in zip(law.blocks, law.theta_rates(s, gamma).values(), strict=True):
        adapted = b.adapted()
        loop.term(
            b.used - b.Theta_star,
            W,
            1 / gamma,
            [x for x, _, _ in adapted],
            [rate[r, c] for _, r, c in adapted],
        )


def _K(loop: Loop, law: cl.Law, Kdot: sp.Matrix, K_star: sp.Matrix, weight: sp.Matrix) -> None:
    """K_tau's rate and its V term tr(K~^T weight K~), K~ = K - K*."""
    loop.term(law.K - K_star, weight, sp.Integer(1), list(law.K), list(Kdot))


def _parts(loop: Loop, cross: sp.Expr) -> tuple[dict[str, Decision], bool | None]:
    """Named parts of the residual and whether the injection part equals ``cross`` exactly
    (None: not decided)."""
    names = ["state_dependent_weights"] + (["injection"] if loop.injection else []) + [
        "adaptation"
    ]
    try:
        R, Rq = loop.residual()
    except BudgetExceeded as err:
        return {k: undecided_budget(err) for k in names}, None
    K = loop.ring
    pieces = {"state_dependent_weights": Rq}
    named: bool | None = None
    if loop.injection:
        mask = K.mask(loop.injection)
        Ru, R = loop.split(R, mask)
        pieces["injection"] = Ru
        try:
            named = K.is_zero(Ru - K.conv(cross)) or None
        except BudgetExceeded:
            named = None
    pieces["adaptation"] = R
    parts: dict[str, Decision] = {}
    for k in names:
        try:
            parts[k] = loop.decide(pieces[k])
        except BudgetExceeded as err:
            parts[k] = undecided_budget(err)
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
        budget = next((parts[k].budget for k in failing if parts[k].budget), None)
        total = Decision(holds, residual, parts[failing[0]].witness, why, budget)
    return TheoremResult(total, parts)


def _pair(loop: Loop, cross: sp.Expr, label: str) -> tuple[TheoremResult, TheoremResult]:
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
        why_all = _combine(parts).decision.why  # every failing part's reason, renamed injection
        injected = TheoremResult(Decision(False, total.residual, total.witness, why_all), parts)
    return plain, injected


def _leader_loop(
    a: Agent, regs: dict[str, Regressor], structure: str | Masks,
    lambda_form: str = gain_form.DEFAULT,
) -> tuple[Loop, sp.Expr]:
    """Theorem 1's loop with a free injection u into the leader's plant, and the cross term."""
    n = a.n
    g = cl.Gains.symbols(n, lambda_form)
    P = cl.general_P(n)
    A, B = cl.reference_matrices(n, g.k_p, g.k_v)
    loop = Loop(sp.zeros(2 * n, 1), P, A)
    (a_sym,), sym = _stand_ins(loop, [a], regs)
    law = cl.leader(a, sym, _masks(structure, regs, cl.LEADER_BLOCKS, n), g)
    loop.e = law.e
    W, explicit = _inverse(a, "Minv")
    if not explicit:
        loop.placeholders.append((a, W))
    dtau, u = symbol_vector("Delta_tau", n), symbol_vector("u", n)
    loop.injection = list(u)
    s = law.s(P)
    _blocks(loop, law, s, g.S, W)
    _K(loop, law, law.K_rate(s, g, dtau), W, g.Lambda_matrix.inv())
    qdd = cl.plant_acceleration(W, a_sym, law.tau_ad + dtau, u)
    i = law.inputs
    dqm, dqdm = cl.reference_rates(i["qm"], i["qdm"], i["r"], law.hedge(dtau), g)
    for syms, rates in ((i["q"], i["qd"]), (i["qd"], qdd), (i["qm"], dqm), (i["qdm"], dqdm)):
        loop.flows.update(zip(syms, rates, strict=True))
    loop.weight_states = a.q
    return loop, 2 * (law.e.T * P * B * W * u)[0, 0]


def theorem_1_pair(
    a: Agent, regs: dict[str, Regressor], structure: str | Masks = st.DEFAULT,
    lambda_form: str = gain_form.DEFAULT,
) -> tuple[TheoremResult, TheoremResult]:
    """(Theorem 1, Theorem 1 with the injection of eq. (8)) from one computation.

    Leader a tracks its hedged reference copy x_m (e = x - x_m) under laws (21).

    Args:
        a: the leader's dynamics.
        regs: regressors "M", "C", "G" of a (in a's symbols).
        structure: estimate structure name (:data:`derive.regressors.structure.STRUCTURES`) or
            explicit 0/1 masks per block key "M", "C", "G".
        lambda_form: the form of Lambda (:data:`derive.mechanics.gain_form.FORMS`).

    Raises:
        UnknownStructureError: unknown structure name. UnknownGainFormError: unknown form.
    """
    loop, cross = _leader_loop(a, regs, structure, lambda_form)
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
    leader: Agent, follower: Agent, regs: dict[str, Regressor], structure: str | Masks,
    lambda_form: str = gain_form.DEFAULT,
) -> tuple[Loop, sp.Expr]:
    """Theorem 2's loop with a free sibling injection u into the leader's plant, and the cross
    term."""
    n = leader.n
    g = cl.Gains.symbols(n, lambda_form)
    P = cl.general_P(n)
    A, B = cl.reference_matrices(n, g.k_p, g.k_v)
    loop = Loop(sp.zeros(2 * n, 1), P, A)
    (lead_sym, foll_sym), sym = _stand_ins(loop, [leader, follower], regs)
    law = cl.follower(leader, follower, sym, _masks(structure, regs, cl.FOLLOWER_BLOCKS, n), g)
    loop.e = law.e
    Wi, explicit_i = _inverse(leader, "Minv_i")
    Wj, explicit_j = _inverse(follower, "Minv_j")
    if not explicit_i:
        loop.placeholders.append((leader, Wi))
    if not explicit_j:
        loop.placeholders.append((follower, Wj))
    dtau, u = symbol_vector("Delta_tau_j", n), symbol_vector("u", n)
    loop.injection = list(u)
    s = law.s(P)
    _blocks(loop, law, s, g.S, Wj)
    _K(loop, law, law.K_rate(s, g, dtau), leader.M * Wj, Wi * g.Lambda_matrix.inv())
    i = law.inputs
    qdd_j = cl.plant_acceleration(Wj, foll_sym, law.tau_ad + dtau)
    qdd_i = cl.plant_acceleration(Wi, lead_sym, i["tau_i"], law.hedge(dtau) + u)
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
    lambda_form: str = gain_form.DEFAULT,
) -> tuple[TheoremResult, TheoremResult]:
    """(Theorem 2, Theorem 2 with sibling injections) from one computation.

    Follower j tracks leader i (e = x_j - x_i) under law (35) with the corrected gravity term and
    laws (39); the follower's deficiency K_tau_j Delta_tau_j is fed into the leader's plant
    (eq. 8). With siblings the leader has further followers whose injections (a free vector u)
    also enter its plant, as in a tree where a node has several children.

    Args:
        regs: "M", "C", "G" in the follower's symbols; "M2M1", "M2M1C1", "M2M1G1" in both.
        structure: estimate structure name or explicit masks per block key (FOLLOWER_BLOCKS).
        lambda_form: the form of Lambda (:data:`derive.mechanics.gain_form.FORMS`); with a
            non-diagonal M_i the weight M_i^-1 Lambda^-1 of K~_tau is symmetric only for
            ``"scalar"``.

    Raises:
        UnknownStructureError: unknown structure name. UnknownGainFormError: unknown form.
    """
    loop, cross = _follower_loop(leader, follower, regs, structure, lambda_form)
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
    assert reg_M.phi is not None  # the caller checked that the regressor exists
    b = cl.block("M", reg_M, sp.zeros(reg_M.phi.cols, 1), masks["M"], n)
    law = cl.Law("follower", n, (b,), sp.zeros(2 * n, 1), cl.K_symbols(n))
    A, _ = cl.reference_matrices(n, g.k_p, g.k_v)
    loop = Loop(law.e, cl.general_P(n), A)
    Wj, explicit = _inverse(follower, "Minv_j")
    if not explicit:
        loop.placeholders.append((follower, Wj))
    _blocks(loop, law, law.s(loop.P), g.S, Wj)
    loop.flows.update(zip(follower.q, follower.qd, strict=True))
    loop.weight_states = follower.q
    try:
        _, Rq = loop.residual()
        # Keep the part quadratic in the Theta_M estimates (even degree >= 2): every other term
        # of Vdot + e^T Q e is at most linear in them or does not contain them.
        K = loop.ring
        est = {K.index[s] for s in loop.estimates if s in K.index}
        keep = {}
        for m, c in Rq.t.items():
            d = sum(e for g, e in K.exponents(m) if g in est)
            if d >= 2 and d % 2 == 0:
                keep[m] = c
        part = loop.decide(Poly(K, keep, Rq.d if keep else 1))
    except BudgetExceeded as err:
        part = undecided_budget(err)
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
