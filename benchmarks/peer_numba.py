"""A JIT peer: the paper's closed loop written by hand with numba (issue 24).

What a user who can write numba would write, from ``../shared/spec/equations.md`` (eqs. 7, 8,
10, 17, 18, 21, 35, 39, 46; the same reading as ``runtime/oracle.py``, without the generated
C): one ``@njit`` right-hand side over flat arrays with explicit loops (no temporaries), and a
``@njit`` Dormand-Prince 5(4) with the runtime's step control (the same tableau, RMS error norm,
safety 0.9, factors in [0.2, 5], steps clipped to hit the samples), so that at equal
tolerances both take comparable step sequences. Spacecraft (n = 3) only, like the oracle; both
estimate structures. The state layout is the runtime's (``runtime.simulate.layout``), so the
trajectories compare entry by entry; ``benchmarks/bench_peer.py`` checks them against the
runtime's before it times anything.

    from benchmarks.peer_numba import simulate_peer
    t, Y, stats = simulate_peer(load("paper_mu1"))
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from elsync.runtime.oracle import Oracle
from elsync.runtime.scenario import Scenario
from elsync.runtime.simulate import initial_state


@njit(cache=False, fastmath=False)
def _actuator(tad: float, mu: float, tmd: float, tmax: float) -> tuple[float, float]:
    """(tau_c, tau) of one axis: the mu-modification (18) and the saturation (10)."""
    c = min(max(tad, -tmd), tmd)
    tc = (tad + mu * c) / (1.0 + mu)
    return tc, min(max(tc, -tmax), tmax)


@njit(cache=False, fastmath=False)
def rhs(t: float, y: np.ndarray, dy: np.ndarray, P: np.ndarray, off: np.ndarray,
        leader: np.ndarray, pred: np.ndarray, order: np.ndarray, J: np.ndarray,
        MM: np.ndarray, MC: np.ndarray, MMC: np.ndarray, tau: np.ndarray,
        inj: np.ndarray, W: np.ndarray) -> None:
    """dy = f(t, y) of the whole network. P: kp, kv, g (S), p12, p22, mu, inject, consistent
    r, then per axis amp, omega, phase, offset, tau_max, tmd, Lambda (3 each). Agents are
    indices 0..N-1; pred[k] is the index of k's predecessor (-1: a leader). tau, inj (N, 3):
    applied torques and injections; W (30,): scratch (no allocation per call)."""
    kp, kv, g, p12, p22, mu = P[0], P[1], P[2], P[3], P[4], P[5]
    inject, consistent = P[6] != 0.0, P[7] != 0.0
    r, wc, sig, acc = W[0:3], W[3:9], W[9:15], W[15:18]
    wl, sv, tad, dta = W[18:21], W[21:24], W[24:27], W[27:30]
    for i in range(3):
        amp, w, ph, o0 = P[8 + i], P[11 + i], P[14 + i], P[17 + i]
        s = np.sin(w * t + ph)
        r[i] = kp * (o0 + amp * s)
        if consistent:
            r[i] += -amp * w * w * s + kv * amp * w * np.cos(w * t + ph)
        dy[i] = y[3 + i]
        dy[3 + i] = -kp * y[i] - kv * y[3 + i] + r[i]
    inj[:] = 0.0
    for pos in range(order.size):
        k = order[pos]
        o = off[k]
        e = o + 6
        q, w = y[o:o + 3], y[o + 3:o + 6]
        x, yy, z = w[0], w[1], w[2]
        wc[0], wc[1], wc[2], wc[3], wc[4], wc[5] = x * z, -x * yy, -yy * z, x * yy, \
            yy * z, -x * z
        if leader[k]:
            for i in range(3):
                acc[i] = -kp * q[i] - kv * w[i] + r[i]
                sv[i] = p12 * (q[i] - y[e + 36 + i]) + p22 * (w[i] - y[e + 39 + i])
            for i in range(3):
                v = 0.0
                for j in range(3):
                    v += MM[i, j] * y[e + i + 3 * j] * acc[j]
                for j in range(6):
                    v += MC[i, j] * y[e + 9 + i + 3 * j] * wc[j]
                tad[i] = v
                tc, ta = _actuator(v, mu, P[23 + i], P[20 + i])
                tau[k, i] = ta
                dta[i] = ta - v
            for i in range(3):
                for j in range(3):
                    dy[e + i + 3 * j] = -g * sv[i] * acc[j] * MM[i, j]
                    dy[e + 27 + i + 3 * j] = P[26 + i] * sv[i] * dta[j]
                for j in range(6):
                    dy[e + 9 + i + 3 * j] = -g * sv[i] * wc[j] * MC[i, j]
            for i in range(3):
                kd = 0.0
                for j in range(3):
                    kd += y[e + 27 + i + 3 * j] * dta[j]
                dy[e + 36 + i] = y[e + 39 + i]
                dy[e + 39 + i] = -kp * y[e + 36 + i] - kv * y[e + 39 + i] + r[i] + kd
        else:
            p = pred[k]
            op = off[p]
            qi, wi = y[op:op + 3], y[op + 3:op + 6]
            xi, yi, zi = wi[0], wi[1], wi[2]
            sig[0], sig[1], sig[2], sig[3], sig[4], sig[5] = yi * zi, -yi * zi, -xi * zi, \
                xi * yi, xi * zi, -xi * yi
            for i in range(3):
                acc[i] = -(kp * (q[i] - qi[i]) + kv * (w[i] - wi[i]))
                wl[i] = tau[p, i]
                sv[i] = p12 * (q[i] - qi[i]) + p22 * (w[i] - wi[i])
            for i in range(3):
                v = 0.0
                for j in range(3):
                    v += MM[i, j] * y[e + i + 3 * j] * acc[j]
                for j in range(6):
                    v += MC[i, j] * y[e + 9 + i + 3 * j] * wc[j]
                for j in range(3):
                    v += MM[i, j] * y[e + 27 + i + 3 * j] * wl[j]
                for j in range(6):
                    v += MMC[i, j] * y[e + 36 + i + 3 * j] * sig[j]
                tad[i] = v
                tc, ta = _actuator(v, mu, P[23 + i], P[20 + i])
                tau[k, i] = ta
                dta[i] = ta - v
            for i in range(3):
                for j in range(3):
                    dy[e + i + 3 * j] = -g * sv[i] * acc[j] * MM[i, j]
                    dy[e + 27 + i + 3 * j] = -g * sv[i] * wl[j] * MM[i, j]
                    dy[e + 54 + i + 3 * j] = P[26 + i] * sv[i] * dta[j]
                for j in range(6):
                    dy[e + 9 + i + 3 * j] = -g * sv[i] * wc[j] * MC[i, j]
                    dy[e + 36 + i + 3 * j] = -g * sv[i] * sig[j] * MMC[i, j]
            if inject:
                for i in range(3):
                    kd = 0.0
                    for j in range(3):
                        kd += y[e + 54 + i + 3 * j] * dta[j]
                    inj[p, i] += kd
    for k in range(off.size):
        o = off[k]
        x, yy, z = y[o + 3], y[o + 4], y[o + 5]
        Jx, Jy, Jz = J[k, 0], J[k, 1], J[k, 2]
        cx = yy * (Jz * z) - z * (Jy * yy)  # omega x J omega
        cy = z * (Jx * x) - x * (Jz * z)
        cz = x * (Jy * yy) - yy * (Jx * x)
        dy[o], dy[o + 1], dy[o + 2] = x, yy, z
        dy[o + 3] = (tau[k, 0] + inj[k, 0] - cx) / Jx
        dy[o + 4] = (tau[k, 1] + inj[k, 1] - cy) / Jy
        dy[o + 5] = (tau[k, 2] + inj[k, 2] - cz) / Jz


_A = np.array([[0, 0, 0, 0, 0, 0],
               [1 / 5, 0, 0, 0, 0, 0],
               [3 / 40, 9 / 40, 0, 0, 0, 0],
               [44 / 45, -56 / 15, 32 / 9, 0, 0, 0],
               [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0, 0],
               [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656, 0]])
_C = np.array([0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1])
_B = np.array([35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])
_E = np.array([71 / 57600, 0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40])


@njit(cache=False, fastmath=False)
def integrate(y: np.ndarray, t_s: np.ndarray, rtol: float, atol: float, h0: float,
              P: np.ndarray, off: np.ndarray, leader: np.ndarray, pred: np.ndarray,
              order: np.ndarray, J: np.ndarray, MM: np.ndarray, MC: np.ndarray,
              MMC: np.ndarray, A: np.ndarray, Cc: np.ndarray, B: np.ndarray,
              E: np.ndarray) -> tuple[np.ndarray, int, int, int]:
    """DOPRI5 from t_s[0] over the samples t_s; (Y (K, D), accepted, rejected, evaluations)."""
    D, N = y.size, off.size
    K = np.zeros((7, D))
    Y = np.empty((t_s.size, D))
    tau, inj = np.zeros((N, 3)), np.zeros((N, 3))
    yt, yn, W = np.empty(D), np.empty(D), np.empty(30)
    Y[0] = y
    t, h = t_s[0], h0
    rhs(t, y, K[0], P, off, leader, pred, order, J, MM, MC, MMC, tau, inj, W)
    nev, acc, rej = 1, 0, 0
    for s in range(1, t_s.size):
        target = t_s[s]
        while target > t:
            hh, clipped = h, False
            if t + hh >= target or target - (t + hh) < 1e-12 * abs(target):
                hh, clipped = target - t, True
            for st in range(1, 6):
                for i in range(D):
                    v = 0.0
                    for j in range(st):
                        v += A[st, j] * K[j, i]
                    yt[i] = y[i] + hh * v
                rhs(t + Cc[st] * hh, yt, K[st], P, off, leader, pred, order, J, MM, MC, MMC,
                    tau, inj, W)
            for i in range(D):
                v = 0.0
                for j in range(6):
                    v += B[j] * K[j, i]
                yn[i] = y[i] + hh * v
            rhs(t + hh, yn, K[6], P, off, leader, pred, order, J, MM, MC, MMC, tau, inj, W)
            nev += 6
            err = 0.0
            for i in range(D):
                v = 0.0
                for j in range(7):
                    v += E[j] * K[j, i]
                q = hh * v / (atol + rtol * max(abs(y[i]), abs(yn[i])))
                err += q * q
            err = np.sqrt(err / D)
            if not err <= 1.0:
                rej += 1
                fac = 0.9 * err ** -0.2 if np.isfinite(err) else 0.1
                h = hh * max(fac, 0.1)
                continue
            acc += 1
            fac = 0.9 * err ** -0.2 if err > 0 else 5.0
            fac = min(5.0, max(0.2, fac))
            if not clipped or hh * fac > h:
                h = hh * fac
            y[:] = yn
            K[0] = K[6]
            t = target if clipped else t + hh
        Y[s] = y
    return Y, acc, rej, nev


class Peer:
    """The peer's arrays for one scenario (built once; ``run`` integrates from y(0))."""

    def __init__(self, sc: Scenario) -> None:
        orc = Oracle(sc)  # the spec's constants and masks (p12, p22, tau_max - delta), no C
        idx = {a.id: k for k, a in enumerate(sc.agents)}
        self.sc = sc
        self.P = np.concatenate([[sc.k_p, sc.k_v, sc.S, orc.p12, orc.p22, sc.mu,
                                  float(sc.inject), float(sc.r_mode == "consistent")],
                                 sc.amplitude, sc.omega, sc.phase, sc.offset, sc.tau_max,
                                 orc.tmd, sc.Lambda]).astype(float)
        self.off = np.array(orc.lay.off, dtype=np.int64)
        self.leader = np.array([a.leader for a in sc.agents])
        self.pred = np.array([-1 if a.leader else idx[a.pred] for a in sc.agents],
                             dtype=np.int64)
        self.order = np.array([idx[a] for a in sc.order], dtype=np.int64)
        self.J = np.array([a.params for a in sc.agents], dtype=float)
        self.masks = (orc.mask_M.astype(float), orc.mask_C.astype(float),
                      orc.mask_MC.astype(float))
        K = int(round(sc.t_final / sc.dt_out)) + 1
        self.t_s = np.arange(K) * sc.dt_out

    def run(self) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
        """(t (K,), Y (K, D), stats) of the whole horizon."""
        sc = self.sc
        Y, acc, rej, nev = integrate(initial_state(sc), self.t_s, sc.rtol, sc.atol, sc.h0,
                                     self.P, self.off, self.leader, self.pred, self.order,
                                     self.J, *self.masks, _A, _C, _B, _E)
        return self.t_s, Y, {"accepted": acc, "rejected": rej, "rhs": nev}


def simulate_peer(sc: Scenario) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """(t, Y, stats) of ``sc`` through the numba peer (compiles on first use)."""
    return Peer(sc).run()
