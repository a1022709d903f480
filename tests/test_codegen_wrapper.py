"""The C wrapper's own computations, bit for bit against CasADi: the step bound (Newton steps as a
loop that stops once its state is done) against the unrolled reference ``stability.step_bound``
(and the float build's bound against the double one), and
``<role>_step`` (one kernel + forward Euler + bound) against CasADi's evaluation of the same
pieces, for both estimate structures; masked-out entries stay bit-identical."""

from __future__ import annotations

import ctypes
import json

import casadi as ca
import numpy as np
import pytest

from elsync.derive import systems
from elsync.derive.codegen import generate, golden
from elsync.derive.codegen.laws import build
from elsync.derive.codegen.selftest import shared_object
from elsync.derive.codegen.stability import step_bound
from elsync.derive.derivation import derive

N = 300
FOLDERS = {}  # system -> its generated library folder (the env fixture's)
P = ctypes.POINTER(ctypes.c_double)


@pytest.fixture(scope="module", params=("spacecraft", "pendulum"))
def env(request, tmp_path_factory):
    name = request.param
    der = derive(systems.load(name))
    folder = tmp_path_factory.mktemp(f"wrap_{name}") / name
    generate(der, folder, [])
    lib = ctypes.CDLL(str(shared_object(folder, folder.parent / "w.so", False)))
    FOLDERS[name] = folder
    return der, build(der), lib, json.loads((folder / "layout.json").read_text())


def _p(a):
    return a.ctypes.data_as(P)


def _gains_limits(rng, n):
    kp, kv = 10 ** rng.uniform(0, 2.5), 10 ** rng.uniform(0, 1.5)
    q, gamma = 10 ** rng.uniform(-1, 1.5), 10 ** rng.uniform(-1, 1.5)
    lam = 10 ** rng.uniform(-1, 1, n)
    tau_max = 10 ** rng.uniform(-1, 0.5, n)
    delta = tau_max * rng.uniform(0.01, 0.9, n)
    mu = 0.0 if rng.random() < 0.1 else 10 ** rng.uniform(-2, 2)
    m_min = 10 ** rng.uniform(-3, 0)
    g = np.r_[kp, kv, q, gamma, lam]
    lim = np.r_[tau_max, delta, mu, m_min]
    return g, lim


def _reference_bound(n):
    S = ca.SX.sym
    kp, kv, q, gam, m, w2, d2 = (S(k) for k in ("k_p", "k_v", "q", "g", "m", "w2", "d2"))
    lam = S("lam", n)
    return {fol: ca.Function("ref", [kp, kv, q, gam, lam, m, w2, d2],
                             [step_bound(kp, kv, q, gam, lam, m, w2, d2, follower=fol)])
            for fol in (False, True)}


def test_step_bound_loop_equals_unrolled_reference(env):
    der, _, lib, _ = env
    n, s = der.spec.n, der.spec.name
    ref = _reference_bound(n)
    rng = np.random.default_rng(11)
    for k in range(N):
        g, lim = _gains_limits(rng, n)
        w2 = 0.0 if k % 10 == 0 else 10 ** rng.uniform(-3, 8)
        dtau2 = 0.0 if k % 10 == 0 else 10 ** rng.uniform(-4, 2)
        for role, fol in (("leader", False), ("follower", True)):
            h = np.zeros(1)
            st = lib[f"{s}_{role}_dt_max"](_p(g), _p(lim), ctypes.c_double(w2),
                                           ctypes.c_double(dtau2), _p(h))
            assert st == 0
            want = float(ref[fol](g[0], g[1], g[2], g[3], g[4:], lim[-1], w2, dtau2))
            assert h[0].tobytes() == np.float64(want).tobytes(), (role, h[0], want)


def test_float_step_bound_within_float_accuracy_of_the_double_one(env):
    """The float library's dt_max (its Newton loop runs to float rounding) against the double
    library's on the same float-representable inputs: relative error <= 1e-5 (the float rule of
    the self-test; measured 6.2e-6 at most over 20 000 inputs, against 5.4e-4 when the loop's
    convergence test used the double tolerance of 256 ulps in float)."""
    der, _, lib, _ = env
    n, s = der.spec.n, der.spec.name
    folder = FOLDERS[s]
    flib = ctypes.CDLL(str(shared_object(folder, folder.parent / "w32.so", True)))
    F = ctypes.POINTER(ctypes.c_float)
    rng = np.random.default_rng(12)
    worst = 0.0
    for k in range(2000):
        g, lim = (x.astype(np.float32) for x in _gains_limits(rng, n))
        w2 = np.float32(0.0 if k % 20 == 0 else 10 ** rng.uniform(-3, 5))
        dtau2 = np.float32(10 ** rng.uniform(-4, 1))
        for role in ("leader", "follower"):
            h, h32 = np.zeros(1), np.zeros(1, np.float32)
            assert lib[f"{s}_{role}_dt_max"](_p(g.astype(float)), _p(lim.astype(float)),
                                             ctypes.c_double(w2), ctypes.c_double(dtau2),
                                             _p(h)) == 0
            assert flib[f"{s}_{role}_dt_max"](g.ctypes.data_as(F), lim.ctypes.data_as(F),
                                              ctypes.c_float(w2), ctypes.c_float(dtau2),
                                              h32.ctypes.data_as(F)) == 0
            worst = max(worst, abs(float(h32[0]) - h[0]) / h[0])
    assert worst <= 1e-5, worst


def _flat(ins):
    return [np.asarray(x, float) for x in ins]


@pytest.mark.parametrize("structure", ["full", "masked"])
def test_step_equals_kernel_plus_euler_bit_for_bit(env, structure):
    der, laws, lib, layout = env
    n, s = der.spec.n, der.spec.name
    ref = _reference_bound(n)
    code = {"full": 0, "masked": 1}[structure]
    for role in ("leader", "follower"):
        f = laws.functions[f"{role}_control_rates"]
        mask = np.zeros(sum(m["size"] for m in layout[role]["members"] if "mask" in m))
        assert lib[f"{s}_{role}_mask_init"](code, _p(mask)) == 0
        full_mask = np.ones(layout[role]["size"])
        full_mask[:mask.size] = mask
        rng = np.random.default_rng(21)
        done = 0
        for _ in range(N):
            g, lim = _gains_limits(rng, n)
            ins = dict(zip(f.name_in(), golden.sample(f, rng), strict=True))
            ins.update({"k_p": g[:1], "k_v": g[1:2], "Q": g[2:3], "S": g[3:4],
                        "Lambda": g[4:], "tau_max": lim[:n], "delta": lim[n:2 * n],
                        "mu": lim[2 * n:2 * n + 1]})
            est = np.concatenate([ins[m["name"]] for m in layout[role]["members"]])
            off = 0
            for m in layout[role]["members"]:
                if "mask" in m:
                    ins[f"mask_{m['name'][6:]}"] = mask[off:off + m["size"]]
                    off += m["size"]
            out = dict(zip(f.name_out(), golden.evaluate(f, [ins[k] for k in f.name_in()]),
                           strict=True))
            fol = role == "follower"
            h = float(ref[fol](g[0], g[1], g[2], g[3], g[4:], lim[-1], out["w2"],
                               out["dtau2"]))
            dt = h * rng.uniform(0.1, 0.99)
            rates = np.concatenate([out["d" + m["name"]] for m in layout[role]["members"]])
            want_est = np.where(full_mask != 0, est + dt * rates, est)
            got_est = est.copy()
            o = np.zeros(5 * n + 1)
            x = np.r_[ins["q"], ins["qd"]]
            if fol:
                xi = np.r_[ins["q_i"], ins["qd_i"]]
                st = lib[f"{s}_follower_step"](_p(x), _p(xi), _p(ins["tau_i"]), _p(g), _p(lim),
                                               _p(mask), ctypes.c_double(dt), _p(got_est), _p(o))
            else:
                st = lib[f"{s}_leader_step"](_p(x), _p(ins["r"]), _p(g), _p(lim), _p(mask),
                                             ctypes.c_double(dt), _p(got_est), _p(o))
            assert st == 0, st
            assert got_est.tobytes() == want_est.tobytes(), role
            assert (got_est[full_mask == 0] == est[full_mask == 0]).all()
            assert o[-1].tobytes() == np.float64(h).tobytes()
            for k, name in enumerate(("tau", "tau_ad", "tau_c", "dtau_ad")):
                assert o[k * n:(k + 1) * n].tobytes() == out[name].tobytes(), name
            done += 1
        assert done == N
