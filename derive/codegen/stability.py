"""Closed-form Lyapunov blocks and the forward-Euler step bound (SX expressions).

**P in closed form.** With K_p = k_p I, K_v = k_v I and Q = q I every block of A_m, Q and hence of
the unique P (P A_m + A_m^T P = -Q) is a scalar times I_n, so the 2n x 2n equation reduces to the
2 x 2 one for a = [[0, 1], [-k_p, -k_v]]; it is solved symbolically once (:func:`lyapunov_blocks`):

    P = [[p11 I, p12 I], [p12 I, p22 I]],  p12 = q / (2 k_p),  p22 = q (1 + k_p) / (2 k_p k_v),
    p11 = k_v p12 + k_p p22,    so  B_m^T P e = p12 e_q + p22 e_qd  (n-vector).

**Step bound.** Freeze the signals (regressor w_k, deficiency Delta_tau) over one step. With
s = B_m^T P e and y = M^-1 sum_k Theta~_k w_k - K~_tau Delta_tau the error/estimate loop closes as
e_q' = e_qd, e_qd' = -k_p e_q - k_v e_qd + y, y' = -G s, G = gamma M^-1 D_w + |Delta_tau|^2 Lambda
(D_w diagonal, the masked regressor energy per row); directions of the estimates that do not
reach y are pure integrators (eigenvalue 0). Per eigenvalue g of G the characteristic polynomial is

    s^3 + k_v s^2 + (k_p + g p22) s + g p12,

which is Hurwitz for every g >= 0 (k_v p22 > p12). Forward Euler with step h is stable for a root
lambda iff |1 + h lambda| < 1, i.e. h < 2 Re(-lambda) / |lambda|^2; the bound is the minimum over
the three roots (Cardano / trigonometric form). G is bounded by
g <= gamma W2 / m_min + lambda_max |Delta_tau|^2 / m_K with W2 = sum_k |w_k|^2 and m_K = 1 for a
leader, m_min for a follower (its K~ enters through M_i^-1). The bound is evaluated at that upper
g and at g = 0 (the reference model alone: h < k_v / k_p when k_v^2 < 4 k_p) and the minimum is
taken; it is exact when G is normal (diagonal M: the spacecraft) because h(g) is unimodal
(it rises slightly for small g when the reference model is overdamped, then falls like 1/g), so
its minimum over [0, g_upper] is at an end (checked numerically in the tests). It ignores the
saturation's dependence on the estimates.
"""

from __future__ import annotations

import math
from functools import lru_cache

import casadi as ca
import sympy as sp

TINY = 1e-30  # division guard (representable in float); real roots are far larger


@lru_cache(maxsize=1)
def lyapunov_blocks() -> tuple[tuple[sp.Symbol, sp.Symbol, sp.Symbol], tuple[sp.Expr, ...]]:
    """((k_p, k_v, q), (p11, p12, p22)): the scalar blocks of P, solved symbolically."""
    kp, kv, qq = sp.symbols("k_p k_v q", positive=True)
    p11, p12, p22 = sp.symbols("p11 p12 p22")
    a = sp.Matrix([[0, 1], [-kp, -kv]])
    p = sp.Matrix([[p11, p12], [p12, p22]])
    eqs = p * a + a.T * p + qq * sp.eye(2)
    sol = sp.solve([eqs[0, 0], eqs[0, 1], eqs[1, 1]], [p11, p12, p22], dict=True)[0]
    return (kp, kv, qq), tuple(sp.factor(sol[v]) for v in (p11, p12, p22))


def p_blocks(kp: ca.SX, kv: ca.SX, qq: ca.SX) -> tuple[ca.SX, ca.SX]:
    """(p12, p22) as SX of the gains (1/s units folded in; q > 0 scales P)."""
    return qq / (2 * kp), qq * (1 + kp) / (2 * kp * kv)


def _cbrt(x: ca.SX) -> ca.SX:
    return ca.sign(x) * ca.power(ca.fabs(x), 1.0 / 3.0)


def euler_bound(kv: ca.SX, kp: ca.SX, p12: ca.SX, p22: ca.SX, g: ca.SX) -> ca.SX:
    """Largest forward-Euler step (s) for s^3 + k_v s^2 + (k_p + g p22) s + g p12 (see module)."""
    a2, a1, a0 = kv, kp + g * p22, g * p12
    shift = a2 / 3
    P = a1 - a2 * a2 / 3
    Qc = 2 * a2 * a2 * a2 / 27 - a2 * a1 / 3 + a0
    D = (Qc / 2) * (Qc / 2) + (P / 3) * (P / 3) * (P / 3)
    # D > 0: one real root and a complex pair. u from the larger-magnitude branch, v = -P / (3 u).
    sD = ca.sqrt(ca.fmax(D, 0))
    big = -Qc / 2 - ca.if_else(Qc >= 0, sD, -sD)
    u = _cbrt(big)
    u_safe = ca.if_else(ca.fabs(u) > TINY, u, TINY)
    v = -P / (3 * u_safe)
    lam1 = u + v - shift
    for _ in range(2):  # Newton polish of the real root (Cardano loses digits when D >> 0)
        dp = (3 * lam1 + 2 * a2) * lam1 + a1
        lam1 = lam1 - ((lam1 + a2) * lam1 * lam1 + a1 * lam1 + a0) / ca.if_else(
            ca.fabs(dp) > TINY, dp, TINY)
    # pair: sum -a2 - lam1, product -a0 / lam1  =>  2 Re(-l) / |l|^2 = (a2 + lam1)(-lam1) / a0
    h_pair = ca.fabs((a2 + lam1) * lam1) / ca.fmax(a0, TINY)
    h_real = 2 / ca.fmax(ca.fabs(lam1), TINY)
    h_one = ca.fmin(h_real, h_pair)
    # a0 = 0 (g = 0): s (s^2 + a2 s + a1); complex pair: a2 / a1, real pair: 4 / (a2 + sqrt(.))
    disc = a2 * a2 - 4 * a1
    h_quad = ca.if_else(disc < 0, a2 / a1, 4 / (a2 + ca.sqrt(ca.fmax(disc, 0))))
    # D <= 0: three real roots t_k = 2 sqrt(-P/3) cos(phi/3 - 2 pi k / 3).
    mP = ca.fmax(-P, TINY)
    rad = 2 * ca.sqrt(mP / 3)
    arg = ca.fmin(ca.fmax(-(Qc / 2) / ca.sqrt(mP * mP * mP / 27), -1), 1)
    phi = ca.acos(arg)
    h_three = None
    for k in range(3):
        lam = rad * ca.cos(phi / 3 - 2 * math.pi * k / 3) - shift
        hk = 2 / ca.fmax(ca.fabs(lam), TINY)
        h_three = hk if h_three is None else ca.fmin(h_three, hk)
    return ca.if_else(a0 > 0, ca.if_else(D > 0, h_one, h_three), h_quad)


def step_bound(kp: ca.SX, kv: ca.SX, qq: ca.SX, gamma: ca.SX, lam: ca.SX, m_min: ca.SX,
               w2: ca.SX, dtau2: ca.SX, follower: bool) -> ca.SX:
    """dt_max (s) for gains, lambda (n), m_min (lower bound of eig M over the parameter set),
    W2 = sum_k |w_k|^2 and |Delta_tau_ad|^2 (see module docstring)."""
    p12, p22 = p_blocks(kp, kv, qq)
    lam_max = lam[0]
    for i in range(1, lam.numel()):
        lam_max = ca.fmax(lam_max, lam[i])
    k_term = lam_max * dtau2 / m_min if follower else lam_max * dtau2
    g = gamma * w2 / m_min + k_term
    return ca.fmin(euler_bound(kv, kp, p12, p22, g), euler_bound(kv, kp, p12, p22, ca.SX(0)))
