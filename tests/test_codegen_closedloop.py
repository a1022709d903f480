"""Proof and kernel come from the same expression objects: the laws code generation compiles are
``derive.proofs.closedloop``'s (the constructors the Lyapunov proofs call), and the CasADi graph
evaluated at exact rational points (the double inputs' exact values) equals the exact value of
those SymPy expressions (rational arithmetic; 50 digits where sin/cos enter)."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from elsync.derive import systems
from elsync.derive.codegen import golden
from elsync.derive.codegen.laws import build
from elsync.derive.derivation import derive
from elsync.derive.proofs import closedloop
from elsync.derive.regressors import structure


@pytest.fixture(scope="module", params=("spacecraft", "pendulum"))
def env(request):
    der = derive(systems.load(request.param))
    return der, build(der)


def _law(der, role):
    n = der.spec.n
    g = closedloop.Gains.symbols(n)
    if role == "leader":
        regs, blocks = der.regressors, closedloop.LEADER_BLOCKS
    else:
        regs, blocks = der.follower_regressors(), closedloop.FOLLOWER_BLOCKS
    masks = {k: structure.mask_symbols(k, n, regs[r].m) for k, r in blocks}
    law = (closedloop.leader(der.own, regs, masks, g) if role == "leader" else
           closedloop.follower(der.leader, der.follower, regs, masks, g))
    return closedloop.kernel(law, g, closedloop.Limits.symbols(n))


@pytest.mark.parametrize("role", ["leader", "follower"])
def test_kernel_expressions_are_closedloop(env, role):
    der, laws = env
    compiled = laws.sympy[f"{role}_control_rates"]
    for name, expr in _law(der, role).items():
        assert compiled[name] == expr, name


def _dyadic(x: np.ndarray) -> np.ndarray:
    """Round to k / 2^12: exactly representable, so the double inputs are the rational ones."""
    return np.round(x * 4096) / 4096


@pytest.mark.parametrize("entry", ["leader_control_rates", "follower_control_rates", "plant"])
def test_casadi_graph_equals_sympy_at_rational_points(env, entry):
    _, laws = env
    f = laws.functions[entry]
    ins_sym = laws.inputs_sympy[entry]
    rng = np.random.default_rng(17)
    for _ in range(8):
        ins = [_dyadic(x) for x in golden.sample(f, rng)]
        for i, nm in enumerate(f.name_in()):  # keep positive inputs positive after rounding
            if nm in ("p", "k_p", "k_v", "Q", "S", "Lambda", "tau_max"):
                ins[i] = np.maximum(ins[i], 1 / 64)
            if nm == "delta":
                ins[i] = np.minimum(np.maximum(ins[i], 1 / 4096), ins[f.name_in().index(
                    "tau_max")] / 2)
        subs = {}
        for nm, x in zip(f.name_in(), ins, strict=True):
            E = ins_sym[nm]
            flat = [E[r, c] for c in range(E.cols) for r in range(E.rows)]
            subs.update({s: sp.Rational(float(v)) for s, v in  # exact value of the double
                         zip(flat, x, strict=True)})
        got = dict(zip(f.name_out(), golden.evaluate(f, ins), strict=True))
        for name, y in got.items():
            if name == "piv":  # the plant's positive-definiteness check, not part of the loop
                continue
            E = laws.sympy[entry][name]
            exact = [E[r, c].xreplace(subs) for c in range(E.cols) for r in range(E.rows)]
            # exact rationals; 50 digits where the system has sin/cos (pendulum)
            exact = [v if v.is_Rational else v.evalf(50) for v in exact]
            assert all(v.is_number for v in exact), name
            want = np.array([float(v) for v in exact])
            scale = max(float(np.max(np.abs(want))), 1.0) if want.size else 1.0
            assert np.max(np.abs(y - want), initial=0.0) <= 1e-12 * scale, (entry, name)
