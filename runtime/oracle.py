"""Plain NumPy/SciPy implementation of the spacecraft network, written from the project equation
spec (shared/spec/equations.md, eqs. 7, 10, 17, 18, 21, 35, 39, 8, 46) without the generated C.

It uses the runtime's state layout (reference, then per agent q, omega, estimates in the member
order of the C structs, column-major) so results compare entry by entry. Test oracle and
benchmark baseline: correct, not fast.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from .scenario import Scenario
from .simulate import Layout, initial_state, layout


def w_C(w: np.ndarray) -> np.ndarray:
    """phi_C(omega) omega (6,): Theta_C* of this order gives C(omega) omega = omega x J omega."""
    x, y, z = w
    return np.array([x * z, -x * y, -y * z, x * y, y * z, -x * z])


def w_MC(wi: np.ndarray) -> np.ndarray:
    """Signal of the M_j M_i^-1 C_i term with its sign in (35) (6,): the columns of Theta_MC* are
    (Jxj Jyi/Jxi, Jxj Jzi/Jxi, Jxi Jyj/Jyi, Jxi Jzj/Jzi, Jyj Jzi/Jyi, Jyi Jzj/Jzi), so that
    Theta_MC* w = -diag(J_j / J_i) (omega_i x J_i omega_i)."""
    x, y, z = wi
    return np.array([y * z, -y * z, -x * z, x * y, x * z, -x * y])


# Remark 7's structure ("masked"): the entries of Theta_k that are nonzero at the truth for a
# diagonal inertia. "full" adapts every entry (the Theorems; eqs. 47-50).
MASKS = {
    "masked": {"M": np.eye(3),
               "C": np.array([[0, 0, 1, 0, 1, 0], [1, 0, 0, 0, 0, 1], [0, 1, 0, 1, 0, 0]], float),
               "MC": np.array([[1, 1, 0, 0, 0, 0], [0, 0, 1, 0, 1, 0], [0, 0, 0, 1, 0, 1]],
                              float)},
    "full": {"M": np.ones((3, 3)), "C": np.ones((3, 6)), "MC": np.ones((3, 6))},
}


class Oracle:
    """f(t, y) of the whole network in NumPy (spacecraft only, n = 3)."""

    def __init__(self, sc: Scenario) -> None:
        if sc.system.name != "spacecraft":
            raise ValueError("the NumPy oracle implements the spacecraft (eq. 46) only")
        self.sc, self.lay = sc, layout(sc)
        self.p12 = sc.Q / (2 * sc.k_p)
        self.p22 = sc.Q * (1 + sc.k_p) / (2 * sc.k_p * sc.k_v)
        self.tmd = sc.tau_max - sc.delta
        self.children = {a.id: [b.id for b in sc.agents if b.pred == a.id] for a in sc.agents}
        self.k = {a.id: i for i, a in enumerate(sc.agents)}
        if sc.structure not in MASKS:
            raise ValueError(f"unknown structure {sc.structure!r}")
        m = MASKS[sc.structure]
        self.mask_M, self.mask_C, self.mask_MC = m["M"], m["C"], m["MC"]

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(q_d, r) (3,) each."""
        sc = self.sc
        ph = sc.omega * t + sc.phase
        qd = sc.offset + sc.amplitude * np.sin(ph)
        r = sc.k_p * qd
        if sc.r_mode == "consistent":
            r = r - sc.amplitude * sc.omega ** 2 * np.sin(ph) \
                + sc.k_v * sc.amplitude * sc.omega * np.cos(ph)
        return qd, r

    def actuator(self, tau_ad: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(tau_c (18), tau (10), dtau_ad = tau - tau_ad)."""
        mu = self.sc.mu
        tau_c = (tau_ad + mu * np.clip(tau_ad, -self.tmd, self.tmd)) / (1 + mu)
        tau = np.clip(tau_c, -self.sc.tau_max, self.sc.tau_max)
        return tau_c, tau, tau - tau_ad

    def rhs(self, t: float, y: np.ndarray, out: dict | None = None) -> np.ndarray:
        """dy/dt (D,); ``out`` receives per agent id (tau_ad, tau_c, tau, u)."""
        sc, lay, n = self.sc, self.lay, 3
        kp, kv, g = sc.k_p, sc.k_v, sc.S
        dy = np.zeros_like(y)
        _, r = self.reference(t)
        dy[:n], dy[n:2 * n] = y[n:2 * n], -kp * y[:n] - kv * y[n:2 * n] + r
        X: dict[int, Any] = {}
        tau: dict[int, Any] = {}
        inj: dict[int, Any] = {}
        sig: dict[int, Any] = {}
        for a in sc.agents:
            o = lay.off[self.k[a.id]]
            X[a.id] = (y[o:o + n], y[o + n:o + 2 * n])
            inj[a.id] = np.zeros(n)
        for aid in sc.order:
            a = sc.agent(aid)
            kk = self.k[aid]
            o = lay.off[kk] + 2 * n
            e = y[o:o + lay.est_len[kk]]
            q, w = X[aid]
            MASK_M, MASK_C, MASK_MC = self.mask_M, self.mask_C, self.mask_MC
            th_M = e[0:9].reshape(3, 3, order="F")
            th_C = e[9:27].reshape(3, 6, order="F")
            de = np.zeros_like(e)
            if a.leader:
                K = e[27:36].reshape(3, 3, order="F")
                qm, qdm = e[36:39], e[39:42]
                acc = -kp * q - kv * w + r
                tad = (th_M * MASK_M) @ acc + (th_C * MASK_C) @ w_C(w)
                tc, ta, dt_ad = self.actuator(tad)
                s = self.p12 * (q - qm) + self.p22 * (w - qdm)
                de[0:9] = (-g * np.outer(s, acc) * MASK_M).flatten(order="F")
                de[9:27] = (-g * np.outer(s, w_C(w)) * MASK_C).flatten(order="F")
                de[27:36] = (np.outer(sc.Lambda * s, dt_ad)).flatten(order="F")
                de[36:39] = qdm
                de[39:42] = -kp * qm - kv * qdm + r + K @ dt_ad
            else:
                qi, wi = X[a.pred]
                th_L = e[27:36].reshape(3, 3, order="F")
                th_MC = e[36:54].reshape(3, 6, order="F")
                K = e[54:63].reshape(3, 3, order="F")
                wM = -(kp * (q - qi) + kv * (w - wi))
                wL, wmc = tau[a.pred], w_MC(wi)
                tad = ((th_M * MASK_M) @ wM + (th_C * MASK_C) @ w_C(w) + (th_L * MASK_M) @ wL
                       + (th_MC * MASK_MC) @ wmc)
                tc, ta, dt_ad = self.actuator(tad)
                s = self.p12 * (q - qi) + self.p22 * (w - wi)
                for sl, wk, mask in ((slice(0, 9), wM, MASK_M), (slice(9, 27), w_C(w), MASK_C),
                                     (slice(27, 36), wL, MASK_M), (slice(36, 54), wmc, MASK_MC)):
                    de[sl] = (-g * np.outer(s, wk) * mask).flatten(order="F")
                de[54:63] = np.outer(sc.Lambda * s, dt_ad).flatten(order="F")
                if sc.inject:
                    inj[a.pred] = inj[a.pred] + K @ dt_ad
            tau[aid] = ta
            sig[aid] = (tad, tc, ta)
            dy[o:o + len(e)] = de
        for a in sc.agents:
            o = lay.off[self.k[a.id]]
            q, w = X[a.id]
            J = a.params
            u = tau[a.id] + inj[a.id]
            dy[o:o + n] = w
            dy[o + n:o + 2 * n] = (u - np.cross(w, J * w)) / J
            if out is not None:
                out[a.id] = (*sig[a.id], u)
        return dy


def simulate_oracle(sc: Scenario, method: str | None = None) -> tuple[np.ndarray, np.ndarray,
                                                                     float, Layout]:
    """(t (K,), y (K, D), wall s, layout): SciPy RK45 (Dormand-Prince 5(4), the scenario's rtol,
    atol) or, with method "rk4" / scenario rk4, a NumPy fixed-step RK4 at sc.dt."""
    orc = Oracle(sc)
    K = int(round(sc.t_final / sc.dt_out)) + 1
    t_s = np.arange(K) * sc.dt_out
    y0 = initial_state(sc)
    method = method or sc.method
    t0 = time.perf_counter()
    if method == "rk4":
        Y = np.empty((K, y0.size))
        Y[0], y, t = y0, y0.copy(), 0.0
        for k in range(1, K):
            while t < t_s[k] - 1e-12 * max(1.0, t_s[k]):
                h = min(sc.dt, t_s[k] - t)
                k1 = orc.rhs(t, y)
                k2 = orc.rhs(t + h / 2, y + h / 2 * k1)
                k3 = orc.rhs(t + h / 2, y + h / 2 * k2)
                k4 = orc.rhs(t + h, y + h * k3)
                y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
                t = t_s[k] if t_s[k] - (t + h) < 1e-12 * max(1.0, t_s[k]) else t + h
            Y[k] = y
    else:
        sol = solve_ivp(orc.rhs, (0.0, t_s[-1]), y0, method="RK45", t_eval=t_s, rtol=sc.rtol,
                        atol=sc.atol, first_step=sc.h0)
        if not sol.success:
            raise RuntimeError(sol.message)
        Y = sol.y.T
    return t_s, Y, time.perf_counter() - t0, orc.lay
