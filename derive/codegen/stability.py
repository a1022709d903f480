"""The forward-Euler step bound (SX expressions).

**P in closed form** is :func:`derive.proofs.closedloop.closed_form_blocks` (solved there once, the
same P the control kernels use): P = [[p11 I, p12 I], [p12 I, p22 I]], p12 = q / (2 k_p),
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
the three roots, found without libm transcendentals (monotone Newton steps on the cubic from a
start next to its real root, stopped by a convergence test, then deflation; see
:func:`euler_bound`). Accuracy, tested against 40-digit mpmath roots: relative error <= 1e-8
(observed 1.8e-9) over random gains and g in [1e-6, 1e10]; <= 1e-8 also 1e-6 away from a triple
root and 1e-10 to 1e-4 away from a double root, where the roots themselves are ill-conditioned.
G is bounded by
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

from ..proofs import closedloop
from .casadi_expr import Walker

TINY = 1e-30  # division guard (representable in float); real roots are far larger


def p_blocks(kp: ca.SX, kv: ca.SX, qq: ca.SX) -> tuple[ca.SX, ca.SX]:
    """(p12, p22) as SX of the gains (1/s units folded in; q > 0 scales P): the closed form of
    :func:`derive.proofs.closedloop.closed_form_blocks`, converted."""
    g = closedloop.Gains.symbols(1)
    _, p12, p22 = closedloop.closed_form_blocks(g.k_p, g.k_v, g.Q)
    walker = Walker({g.k_p: kp, g.k_v: kv, g.Q: qq})
    return walker.scalar(p12), walker.scalar(p22)


NEWTON_STEPS = 48  # loop cap (observed: median 1, at most 9; 20 next to a triple root, 33 on it)
# Convergence test: predicted remaining error <= tol |s|, tol = max(TOL_REL, eps / 4). In double
# TOL_REL (256 ulps) leaves 5 orders of margin to the stated 1e-8 for the predictor's misses near
# multiple roots; in float it is below one ulp, so the float loop runs to rounding (eps / 4:
# measured, a 4-ulp tolerance let float dt_max drift 2.5e-5 from double, against 6.2e-6 at
# rounding).
TOL_REL = 2.0**-44
EPS_DOUBLE = 2.0**-52  # DBL_EPSILON: the eps of the double library (FLT_EPSILON for float)

# The Newton state of the bound vector: iterate s, last step, done flag (0/1).
STATE = ("s", "prev", "done")


def bound_start(kv: ca.SX, kp: ca.SX, p12: ca.SX, p22: ca.SX, g: ca.SX,
                eps: ca.SX) -> dict[str, ca.SX]:
    """Coefficients a2, a1, a0 of the cubic, the side sig of its Newton iteration, the
    convergence tolerance tol = max(TOL_REL, eps / 4), and the Newton state after the first step
    (see :func:`euler_bound`)."""
    a2, a1, a0 = kv, kp + g * p22, g * p12
    up = 2 * a2 * a2 * a2 / 27 - a2 * a1 / 3 + a0 >= 0  # p(-a2/3) >= 0: real root left of it
    step_up = (a0 - a1 * a2) / (a2 * a2 + a1)  # p(-a2) / p'(-a2)
    step_down = a0 / ca.fmax(a1, TINY)  # p(0) / p'(0)
    return {"a2": a2, "a1": a1, "a0": a0, "sig": ca.if_else(up, 1, -1),
            "tol": ca.fmax(TOL_REL, eps / 4), "s": ca.if_else(up, -a2 - step_up, -step_down),
            "prev": ca.if_else(up, step_up, step_down), "done": ca.SX(0)}


def bound_newton(b: dict[str, ca.SX]) -> tuple[ca.SX, ca.SX]:
    """One Newton step on the cubic: the next state ((s, prev), done), unchanged once done.

    Done when the step no longer moves toward the root (sig step >= 0: converged to rounding)
    or when its predicted remaining error |step|^3 / prev^2 (quadratic convergence: step^2 K
    with K = |step| / prev^2; linear convergence with ratio rho: rho |step|) is at most
    tol |s|."""
    s, a2, a1, a0 = b["s"], b["a2"], b["a1"], b["a0"]
    p = ((s + a2) * s + a1) * s + a0
    dp = (3 * s + 2 * a2) * s + a1
    step = p / ca.fmax(dp, TINY)
    s1 = s - step
    prev = b["prev"]
    conv = ca.logic_or(ca.logic_not(b["sig"] * step < 0),
                       ca.fabs(step) * step * step <= b["tol"] * ca.fabs(s1) * prev * prev)
    done = b["done"] != 0
    return (ca.vertcat(ca.if_else(done, s, s1), ca.if_else(done, prev, step)),
            ca.if_else(ca.logic_or(done, conv), 1, 0))


def bound_finish(b: dict[str, ca.SX]) -> ca.SX:
    """Deflate the real root s and return the step bound (see :func:`euler_bound`)."""
    a2, a1, a0 = b["a2"], b["a1"], b["a0"]
    lam1 = ca.fmin(b["s"], -TINY)  # real roots are negative (Hurwitz)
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


def euler_bound(kv: ca.SX, kp: ca.SX, p12: ca.SX, p22: ca.SX, g: ca.SX,
                eps: ca.SX | float = EPS_DOUBLE) -> ca.SX:
    """Largest forward-Euler step (s) for p(s) = s^3 + k_v s^2 + (k_p + g p22) s + g p12 (see
    module); eps: the machine epsilon of the real type the kernels run in.

    Only +, -, *, /, sqrt, fabs, fmin, fmax (correctly rounded in IEEE 754, so the generated C
    gives the same bits with any libm). The real roots lie in (-a2, 0) (Hurwitz: each real root
    is -a2 minus the real parts of the other two). p is convex right of its inflection point
    -a2/3 and concave left of it. If p(-a2/3) >= 0 the real root r wanted (the only one, or the
    leftmost) is left of -a2/3, where p is concave and increasing: Newton from -a2 increases
    monotonically to r. Otherwise r (the only one, or the rightmost) is right of -a2/3, where p
    is convex and increasing: Newton from 0 decreases monotonically to r. The first step is
    done in :func:`bound_start`; each :func:`bound_newton` step stops by its convergence test;
    the other two roots are those of the deflated s^2 + (a2 + r) s - a0 / r.

    This unrolled composition of :func:`bound_start`, NEWTON_STEPS x :func:`bound_newton` and
    :func:`bound_finish` is the reference; the generated C runs the same three kernels with the
    Newton steps as a loop in the wrapper that stops once done (every further step returns the
    same state), so both give identical results (tested).
    """
    b = bound_start(kv, kp, p12, p22, g, ca.SX(eps) if isinstance(eps, float) else eps)
    for _ in range(NEWTON_STEPS):
        state, done = bound_newton(b)
        b = {**b, **dict(zip(STATE, [*ca.vertsplit(state), done], strict=True))}
    return bound_finish(b)


def g_upper(gamma: ca.SX, lam: ca.SX, m_min: ca.SX, m_k: ca.SX, w2: ca.SX,
            dtau2: ca.SX) -> ca.SX:
    """Upper bound of the eigenvalues of G: gamma W2 / m_min + lambda_max |dtau|^2 / m_K
    (m_K = 1 for a leader, m_min for a follower; x / 1 == x exactly, so one expression serves
    both). The divisions involve gains only, so they run before the kernel's W2 and |dtau|^2
    arrive (off the step's critical path)."""
    lam_max = lam[0]
    for i in range(1, lam.numel()):
        lam_max = ca.fmax(lam_max, lam[i])
    return w2 * (gamma / m_min) + dtau2 * (lam_max / m_k)


def step_bound(kp: ca.SX, kv: ca.SX, qq: ca.SX, gamma: ca.SX, lam: ca.SX, m_min: ca.SX,
               w2: ca.SX, dtau2: ca.SX, follower: bool, eps: float = EPS_DOUBLE) -> ca.SX:
    """dt_max (s) for gains, lambda (n), m_min (lower bound of eig M over the parameter set),
    W2 = sum_k |w_k|^2 and |Delta_tau_ad|^2 (see module docstring)."""
    p12, p22 = p_blocks(kp, kv, qq)
    g = g_upper(gamma, lam, m_min, m_min if follower else ca.SX(1), w2, dtau2)
    return ca.fmin(euler_bound(kv, kp, p12, p22, g, eps), quadratic_bound(kv, kp))
