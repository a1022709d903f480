"""Back-to-back: C kernels vs CasADi (0 ULP, fresh vectors), vs an independent NumPy/lambdify
implementation of the laws (<= 1e-12 relative), and the float build vs the double build."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from derive import systems
from derive.codegen import generate, golden
from derive.codegen.laws import build
from derive.codegen.selftest import KernelLib, shared_object
from derive.derivation import derive

SYSTEMS = ("spacecraft", "pendulum")
N_VECTORS = 200


@pytest.fixture(scope="module", params=SYSTEMS)
def env(request, tmp_path_factory):
    name = request.param
    der = derive(systems.load(name))
    folder = tmp_path_factory.mktemp(f"b2b_{name}") / name
    generate(der, folder, [])
    laws = build(der)
    lib = KernelLib(shared_object(folder, folder.parent / "k64.so", False), False)
    flib = KernelLib(shared_object(folder, folder.parent / "k32.so", True), True)
    return der, laws, lib, flib


def _sizes(f):
    return [f.nnz_out(i) for i in range(f.n_out())]


def test_zero_ulp_fresh_vectors(env):
    _, laws, lib, _ = env
    for f in laws.functions.values():
        rng = np.random.default_rng(12345)
        for _ in range(N_VECTORS):
            ins = golden.sample(f, rng)
            want = np.concatenate(golden.evaluate(f, ins))
            got = np.concatenate(lib.call(f.name(), ins, _sizes(f)))
            assert got.view(np.uint64).tolist() == want.view(np.uint64).tolist(), f.name()


def test_float_build_close_to_double(env):
    """Same float-representable inputs; error relative to the kernel's full-scale output (max |d|
    over all vectors: a per-vector relative error is cancellation-limited, see REPORT)."""
    _, laws, lib, flib = env
    for f in laws.functions.values():
        rng = np.random.default_rng(7)
        err, scale = 0.0, 1e-30
        for _ in range(N_VECTORS):
            ins = [x.astype(np.float32).astype(float) for x in golden.sample(f, rng)]
            ref = np.concatenate(lib.call(f.name(), ins, _sizes(f)))
            got = np.concatenate(flib.call(f.name(), ins, _sizes(f))).astype(float)
            err, scale = max(err, np.max(np.abs(got - ref))), max(scale, np.max(np.abs(ref)))
        assert err <= 1e-5 * scale, (f.name(), err / scale)


# ---- independent reference: lambdify of the derived expressions + numerical Lyapunov P ----

def _lyap_s(kp, kv, q, e_q, e_qd):
    """B_m^T P e with P from the Kronecker form of P A + A^T P = -Q (NumPy, no closed form)."""
    n = e_q.size
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-kp * np.eye(n), -kv * np.eye(n)]])
    K = np.kron(np.eye(2 * n), A.T) + np.kron(A.T, np.eye(2 * n))
    P = np.linalg.solve(K, -q * np.eye(2 * n).ravel(order="F")).reshape(2 * n, 2 * n, order="F")
    return (P @ np.concatenate([e_q, e_qd]))[n:]


class Reference:
    def __init__(self, der, laws):
        self.der, self.laws = der, laws
        spec = der.spec
        own = (*spec.q, *spec.qd)
        pair = (*der.follower.q, *der.follower.qd, *der.leader.q, *der.leader.qd)
        self.lead_phi = {b.key: sp.lambdify([own], sp.Matrix(der.regressors[b.regressor].phi))
                         for b in laws.leader_blocks if b.size}
        fr = der.follower_regressors()
        self.foll_phi = {b.key: sp.lambdify([pair], sp.Matrix(fr[b.regressor].phi))
                         for b in laws.follower_blocks if b.size}
        args = [own, spec.parameters]
        self.M = sp.lambdify(args, der.dynamics.M)
        self.C = sp.lambdify(args, der.dynamics.C)
        self.G = sp.lambdify(args, der.dynamics.G)

    def theta(self, d, key):
        n = self.laws.n
        return d[f"Theta_{key}"].reshape(n, -1, order="F") * self.mask(d, key)

    def mask(self, d, key):
        return d[f"mask_{key}"].reshape(self.laws.n, -1, order="F")

    @staticmethod
    def actuator(tad, d):
        tmd = d["tau_max"] - d["delta"]
        tc = (tad + d["mu"] * np.clip(tad, -tmd, tmd)) / (1 + d["mu"])
        tau = np.clip(tc, -d["tau_max"], d["tau_max"])
        return tc, tau, tau - tad

    def leader(self, d):
        x = np.concatenate([d["q"], d["qd"]])
        a = -d["kp"] * d["q"] - d["kv"] * d["qd"] + d["r"]
        sig = {"M": a, "C": d["qd"], "G": np.ones(1)}
        w = {k: np.asarray(f(x), float) @ sig[k] for k, f in self.lead_phi.items()}
        tad = sum((self.theta(d, k) @ w[k] for k in w), np.zeros(self.laws.n))
        return w, tad, *self.actuator(tad, d)

    def follower(self, d):
        x = np.concatenate([d["q"], d["qd"], d["q_i"], d["qd_i"]])
        eb, ebd = d["q"] - d["q_i"], d["qd"] - d["qd_i"]
        one = np.ones(1)
        sig = {"M": -(d["kp"] * eb + d["kv"] * ebd), "C": d["qd"], "L": d["tau_i"],
               "MC": -d["qd_i"], "G": one, "MG": -one}
        w = {k: np.asarray(f(x), float) @ sig[k] for k, f in self.foll_phi.items()}
        tad = sum((self.theta(d, k) @ w[k] for k in w), np.zeros(self.laws.n))
        return w, tad, *self.actuator(tad, d)

    def rates(self, d, w, dtau, e_q, e_qd):
        s = _lyap_s(d["kp"], d["kv"], d["qlyap"], e_q, e_qd)
        out = {f"dTheta_{k}": -d["gamma"] * np.outer(s, w[k]) * self.mask(d, k) for k in w}
        out["dK_tau"] = np.outer(d["lambda"] * s, dtau)
        out["w2"] = sum(float(np.sum(x ** 2)) for x in w.values())
        out["dtau2"] = float(np.sum(dtau ** 2))
        return out

    def expected(self, entry, d):
        n = self.laws.n
        if entry == "refmodel":
            K = d["K_tau"].reshape(n, n, order="F")
            return {"dqm": d["qdm"],
                    "dqdm": -d["kp"] * d["qm"] - d["kv"] * d["qdm"] + d["r"] + K @ d["dtau_ad"]}
        if entry == "plant":
            x = np.concatenate([d["q"], d["qd"]])
            M, C, G = (np.asarray(f(x, d["p"]), float) for f in (self.M, self.C, self.G))
            piv = np.diag(np.linalg.cholesky(M)) ** 2  # LDL^T pivots
            return {"dq": d["qd"], "dqd": np.linalg.solve(M, d["tau"] - C @ d["qd"] - G.ravel()),
                    "piv": piv}
        K = d["K_tau"].reshape(n, n, order="F")
        if entry == "leader_control_rates":
            w, tad, tc, tau, dtau = self.leader(d)
            ctl = {"tau_ad": tad, "tau_c": tc, "tau": tau, "dtau_ad": dtau}
            rates = self.rates(d, w, dtau, d["q"] - d["qm"], d["qd"] - d["qdm"])
            dqdm = -d["kp"] * d["qm"] - d["kv"] * d["qdm"] + d["r"] + K @ dtau
            return {**ctl, **rates, "dqm": d["qdm"], "dqdm": dqdm}
        w, tad, tc, tau, dtau = self.follower(d)
        ctl = {"tau_ad": tad, "tau_c": tc, "tau": tau, "dtau_ad": dtau, "inject": K @ dtau}
        rates = self.rates(d, w, dtau, d["q"] - d["q_i"], d["qd"] - d["qd_i"])
        return {**ctl, **rates}


ENTRIES = ("plant", "leader_control_rates", "follower_control_rates")


def test_c_matches_lambdify(env):
    der, laws, lib, _ = env
    ref = Reference(der, laws)
    for entry in ENTRIES:
        f = laws.functions[entry]
        rng = np.random.default_rng(99)
        worst = 0.0
        for _ in range(N_VECTORS):
            ins = golden.sample(f, rng)
            d = {nm: (x if x.size > 1 or nm in ("q", "qd", "r", "qm", "qdm", "q_i", "qd_i",
                                                  "tau_i", "tau", "tau_max", "delta", "lambda",
                                                  "dtau_ad", "p") else x[0])
                 for nm, x in zip(f.name_in(), ins, strict=True)}
            got = dict(zip(f.name_out(), lib.call(f.name(), ins, _sizes(f)), strict=True))
            exp = ref.expected(entry, d)
            for k, y in got.items():
                e = np.asarray(exp[k], float).ravel(order="F")
                # floor 1: dtau_ad = tau - tau_ad cancels to ~1e-17 where the torques are O(1)
                scale = max(float(np.max(np.abs(e))), 1.0) if e.size else 1.0
                err = float(np.max(np.abs(y - e))) / scale if e.size else 0.0
                assert err <= 1e-12, (entry, k, y, e)
                worst = max(worst, err)
