"""Independent oracle: Pinocchio's rigid-body algorithms on the same planar arms.

The arm is built programmatically (revolute joints about z, links along x of known length,
gravity along -y), with random physical parameters; M(q) (CRBA), C(q, qd) qd (non-linear effects
minus gravity) and g(q) must match the symbolic derivation (base parameters mapped from the
same physical values) within 1e-10 relative at random states.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from elsync.derive.mechanics.lagrange import dynamics
from elsync.derive.mechanics.model import spec_from_fields
from elsync.derive.systems._planar_arm import HALF, G, planar_arm_physical

pin = pytest.importorskip("pinocchio")


def _pinocchio_arm(n: int, values: dict[str, float], length: float) -> object:
    model = pin.Model()
    model.gravity.linear = np.array([0.0, -float(G), 0.0])
    parent = 0
    for k in range(1, n + 1):
        placement = pin.SE3(np.eye(3), np.array([length if k > 1 else 0.0, 0.0, 0.0]))
        joint = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{k}")
        m, c, ic = values[f"m_{k}"], values[f"c_{k}"], values[f"Ic_{k}"]
        inertia = pin.Inertia(m, np.array([c, 0.0, 0.0]), np.diag([ic, ic, ic]))
        model.appendBodyToJoint(joint, inertia, pin.SE3.Identity())
        parent = joint
    return model


@pytest.mark.parametrize("n", [2, 3])
def test_planar_arm_matches_pinocchio(n: int) -> None:
    f = planar_arm_physical(n)
    spec = spec_from_fields(
        f"arm{n}", DESCRIPTION="oracle", KIND="lagrangian", q=f["q"], qd=f["qd"],
        physical_parameters=f["physical_parameters"], lagrangian=f["lagrangian"],
        physical_nominal=f["physical_nominal"],
    )
    dyn = dynamics(spec)
    rng = np.random.default_rng(4)
    for _ in range(3):
        phys = {}
        for p in f["physical_parameters"]:
            lo, hi = {"m": (0.5, 3.0), "c": (0.05, 0.45), "I": (0.005, 0.1)}[p.name[0]]
            phys[p] = float(rng.uniform(lo, hi))
        model = _pinocchio_arm(n, {p.name: v for p, v in phys.items()}, float(HALF))
        data = model.createData()
        base = {b: float(e.xreplace(phys)) for b, e in zip(
            spec.physical.base, spec.physical.expressions, strict=True)}
        args = (*spec.q, *spec.qd)
        M_f = sp.lambdify(args, dyn.M.xreplace(base), "numpy")
        Cqd_f = sp.lambdify(args, (dyn.C * sp.Matrix(spec.qd)).xreplace(base), "numpy")
        G_f = sp.lambdify(args, dyn.G.xreplace(base), "numpy")
        for _ in range(4):
            q = rng.uniform(-np.pi, np.pi, n)
            v = rng.uniform(-2.0, 2.0, n)
            M_pin = pin.crba(model, data, q)
            M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
            g_pin = pin.computeGeneralizedGravity(model, data, q)
            cqd_pin = pin.nonLinearEffects(model, data, q, v) - g_pin
            M_sym = np.array(M_f(*q, *v), dtype=float)
            Cqd_sym = np.array(Cqd_f(*q, *v), dtype=float).ravel()
            g_sym = np.array(G_f(*q, *v), dtype=float).ravel()
            for ours, ref in ((M_sym, M_pin), (Cqd_sym, cqd_pin), (g_sym, g_pin)):
                scale = max(1.0, float(np.max(np.abs(ref))))
                assert np.max(np.abs(ours - ref)) <= 1e-10 * scale
