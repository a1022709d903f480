"""The forward-Euler step bound (SX expressions).

**P in closed form** is :func:`derive.closedloop.closed_form_blocks` (solved there once, the same
P the control kernels use): P = [[p11 I, p12 I], [p12 I, p22 I]], p12 = q / (2 k_p),
p22 = q (1 + k_p) / (2 k_p k_v), so B_m^T P e = p12 e_q + p22 e_qd (n-vector); :func:`p_blocks`
converts it to SX.

**Step bound.** Freeze the signals (regressor w_k, deficiency Delta_tau) over one step. With
s = B_m^T P e and y = M^-1 sum_k Theta~_k w_k - K~_tau Delta_tau the error/estimate loop closes as
e_q' = e_qd, e_qd' = -k_p e_q - k_v e_qd + y, y' = -G s, G = gamma M^-1 D_w + |Delta_tau|^2 Lambda
(D_w diagonal, the masked regressor energy per row); directions of the estimates that do not
reach y are pure integrators (eigenvalue 0). Per eigenvalue g of G the characteristic polynomial is

    s^3 + k_v s^2 + (k_p + g p22) s + g p12,

which is Hurwitz for every g >= 0 (k_v p22 > p12). Forward Euler with step h is stable for a root
lambda iff |1 + h lambda| < 1, i.e. h < 2 Re(-lambda) / |lambda|^2; the bound is the minimum over
the three roots, found without libm transcendentals (a fixed number of monotone Newton steps on
the depressed cubic, then deflation; see :func:`euler_bound`). Accuracy, tested against 40-digit
mpmath roots: relative error <= 1e-8 (observed 1.4e-9) over random gains and g in
[1e-6, 1e10]; <= 1e-8 also 1e-6 away from a triple root, where the roots themselves are
ill-conditioned (observed 1.2e-10). G is bounded by
g <= gamma W2 / m_min + lambda_max |Delta_tau|^2 / m_K with W2 = sum_k |w_k|^2 and m_K = 1 for a
leader, m_min for a follower (its K~ enters through M_i^-1). The bound is evaluated at that upper
g and at g = 0 (the reference model alone: h < k_v / k_p when k_v^2 < 4 k_p) and the minimum is
taken; it is exact when G is normal (diagonal M: the spacecraft) because h(g) is unimodal
(it rises slightly for small g when the reference model is overdamped, then falls like 1/g), so
its minimum over [0, g_upper] is at an end (checked numerically in the tests). It ignores the
saturation's dependence on the estimates.
"""

from __future__ import annotations

import casadi as ca

from .. import closedloop
from .casadi_expr import Walker

TINY = 1e-30  # division guard (representable in float); real roots are far larger


def p_blocks(kp: ca.SX, kv: ca.SX, qq: ca.SX) -> tuple[ca.SX, ca.SX]:
    """(p12, p22) as SX of the gains (1/s units folded in; q > 0 scales P): the closed form of
    :func:`derive.closedloop.closed_form_blocks`, converted."""
    g = closedloop.Gains.symbols(1)
    _, p12, p22 = closedloop.closed_form_blocks(g.kp, g.kv, g.q_Q)
    walker = Walker({g.kp: kp, g.kv: kv, g.q_Q: qq})
    return walker.scalar(p12), walker.scalar(p22)


NEWTON_STEPS = 32  # fixed count; monotone convergence (see euler_bound), accuracy in the tests


def bound_start(kv: ca.SX, kp: ca.SX, p12: ca.SX, p22: ca.SX, g: ca.SX) -> dict[str, ca.SX]:
    """Coefficients and Newton start of :func:`euler_bound` (see there): a2, a1, a0, P, |Q|,
    sign(Q), the bracket end hi and u0."""
    a2, a1, a0 = kv, kp + g * p22, g * p12
    P = a1 - a2 * a2 / 3
    Qc = 2 * a2 * a2 * a2 / 27 - a2 * a1 / 3 + a0
    return {"a2": a2, "a1": a1, "a0": a0, "P": P, "aQ": ca.fabs(Qc),
            "sgn": ca.if_else(Qc >= 0, 1, -1), "hi": -ca.sqrt(ca.fmax(-P, 0) / 3),
            "u": -(ca.fmax(2 * a2, a0 / ca.fmax(a1, TINY)) + a2 / 3)}


def bound_newton(u: ca.SX, P: ca.SX, aQ: ca.SX, hi: ca.SX) -> ca.SX:
    """One monotone step on f(u) = u^3 + P u + |Q| (triple step when it stays bracketed)."""
    f = (u * u + P) * u + aQ
    step = f / ca.fmax(3 * u * u + P, TINY)
    ut = u - 3 * step
    ft = (ut * ut + P) * ut + aQ
    return ca.if_else(ca.logic_and(ut <= hi, ft <= 0), ut, u - step)


def bound_finish(b: dict[str, ca.SX], u: ca.SX) -> ca.SX:
    """Polish the real root, deflate, and return the step bound (see :func:`euler_bound`)."""
    a2, a1, a0 = b["a2"], b["a1"], b["a0"]
    lam1 = b["sgn"] * u - a2 / 3
    for _ in range(2):  # Newton polish on the original cubic
        dp = (3 * lam1 + 2 * a2) * lam1 + a1
        lam1 = lam1 - ((lam1 + a2) * lam1 * lam1 + a1 * lam1 + a0) / ca.if_else(
            ca.fabs(dp) > TINY, dp, TINY)
    lam1 = ca.fmin(lam1, -TINY)  # real roots are negative (Hurwitz)
    h_real = 2 / ca.fabs(lam1)
    # deflated quadratic s^2 + b s + c (b = a2 + r > 0, c = -a0 / r > 0 for a Hurwitz cubic)
    bb = ca.fabs(a2 + lam1)
    c = ca.fmax(-a0 / lam1, TINY)
    dq = bb * bb - 4 * c
    # complex pair: 2 Re(-l) / |l|^2 = b / c; real pair: 2 / max|l| = 4 / (b + sqrt(dq))
    h_rest = ca.if_else(dq < 0, bb / c, 4 / (bb + ca.sqrt(ca.fmax(dq, 0))))
    h_one = ca.fmin(h_real, h_rest)
    return ca.if_else(a0 > 0, h_one, quadratic_bound(a2, a1))


def quadratic_bound(a2: ca.SX, a1: ca.SX) -> ca.SX:
    """a0 = 0 (g = 0): s (s^2 + a2 s + a1); complex pair: a2 / a1, real pair:
    4 / (a2 + sqrt(a2^2 - 4 a1))."""
    disc = a2 * a2 - 4 * a1
    return ca.if_else(disc < 0, a2 / a1, 4 / (a2 + ca.sqrt(ca.fmax(disc, 0))))


def euler_bound(kv: ca.SX, kp: ca.SX, p12: ca.SX, p22: ca.SX, g: ca.SX) -> ca.SX:
    """Largest forward-Euler step (s) for s^3 + k_v s^2 + (k_p + g p22) s + g p12 (see module).

    Only +, -, *, /, sqrt, fabs, fmin, fmax (correctly rounded in IEEE 754, so the generated C
    gives the same bits with any libm). One real root r: with t = s + a2/3 the depressed cubic
    t^3 + P t + Q, sign-normalized to f(u) = u^3 + P u + |Q| (t = sign(Q) u), has its
    largest-magnitude root u* < 0 left of its local maximum, where f is concave and increasing.
    All real roots of the cubic lie in (-B, 0), B = max(2 a2, a0 / a1) (for x >= B,
    p(-x) < 0), so u0 = -(B + a2/3) <= u*, and Newton from u0 increases monotonically to u*
    without overshoot. Each of the NEWTON_STEPS steps tries the triple step u - 3 f/f' (exact for
    a pure cube, the slow near-triple-root case) and keeps it only if it stays in the bracket
    (u <= -sqrt(max(-P, 0)/3), f(u) <= 0, hence still <= u*), else takes the Newton step. Two
    Newton steps on the original cubic polish r (P, Q lose digits by cancellation); the other two
    roots are those of the deflated s^2 + (a2 + r) s - a0 / r.

    This unrolled composition of :func:`bound_start`, NEWTON_STEPS x :func:`bound_newton` and
    :func:`bound_finish` is the reference; the generated C runs the same three kernels with the
    Newton steps as a loop in the wrapper that stops at a fixed point u_{k+1} == u_k (every
    further step would return the same bits), so both give identical results (tested).
    """
    b = bound_start(kv, kp, p12, p22, g)
    u = b["u"]
    for _ in range(NEWTON_STEPS):
        u = bound_newton(u, b["P"], b["aQ"], b["hi"])
    return bound_finish(b, u)


def g_upper(gamma: ca.SX, lam: ca.SX, m_min: ca.SX, m_k: ca.SX, w2: ca.SX,
            dtau2: ca.SX) -> ca.SX:
    """Upper bound of the eigenvalues of G: gamma W2 / m_min + lambda_max |dtau|^2 / m_K
    (m_K = 1 for a leader, m_min for a follower; x / 1 == x exactly, so one expression serves
    both)."""
    lam_max = lam[0]
    for i in range(1, lam.numel()):
        lam_max = ca.fmax(lam_max, lam[i])
    return gamma * w2 / m_min + lam_max * dtau2 / m_k


def step_bound(kp: ca.SX, kv: ca.SX, qq: ca.SX, gamma: ca.SX, lam: ca.SX, m_min: ca.SX,
               w2: ca.SX, dtau2: ca.SX, follower: bool) -> ca.SX:
    """dt_max (s) for gains, lambda (n), m_min (lower bound of eig M over the parameter set),
    W2 = sum_k |w_k|^2 and |Delta_tau_ad|^2 (see module docstring)."""
    p12, p22 = p_blocks(kp, kv, qq)
    g = g_upper(gamma, lam, m_min, m_min if follower else ca.SX(1), w2, dtau2)
    return ca.fmin(euler_bound(kv, kp, p12, p22, g), euler_bound(kv, kp, p12, p22, ca.SX(0)))
