"""``elsync check ROBOT.urdf --against pinocchio``: the symbolic M(q), C(q, qd) qd and g(q) of a
URDF's chain (``elsync.derive.mechanics.urdf``) against Pinocchio's algorithms on the same file,
at random states; prints the worst relative error of each. Exit 0 when all are within the
tolerance, 1 when one is not, 2 on bad input."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="elsync check", description=__doc__.split("\n\n")[0])
    p.add_argument("robot", type=Path, help="a URDF file")
    p.add_argument("--against", required=True, choices=["pinocchio"])
    p.add_argument("--unknown", default="masses", choices=["masses", "all"],
                   help="the unknown parameters of the symbolic model (default masses)")
    p.add_argument("--states", type=int, default=20, help="random states (default 20)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--tolerance", type=float, default=1e-9)
    return p


def compare(path: Path, unknown: str, states: int, seed: int) -> dict[str, float]:
    """Worst relative error of M, C qd and g over ``states`` random states."""
    import pinocchio as pin
    import sympy as sp

    from .derive.mechanics import urdf
    from .derive.mechanics.lagrange import dynamics

    spec = urdf.system(path, unknown=unknown)
    values = ({b: e.xreplace(spec.physical.nominal) for b, e in
               zip(spec.physical.base, spec.physical.expressions, strict=True)}
              if spec.physical is not None else dict(spec.nominal))
    dyn = dynamics(spec)
    args = (*spec.q, *spec.qd)
    fs = {"M": sp.lambdify(args, dyn.M.xreplace(values), "numpy"),
          "C qd": sp.lambdify(args, (dyn.C * sp.Matrix(spec.qd)).xreplace(values), "numpy"),
          "g": sp.lambdify(args, dyn.G.xreplace(values), "numpy")}
    model = pin.buildModelFromXML(path.read_text())
    model.gravity.linear = np.array([0.0, 0.0, -9.81])
    data = model.createData()
    if model.nq != len(spec.q):
        raise ValueError(f"Pinocchio sees {model.nq} coordinates, the URDF loader {len(spec.q)}")
    rng = np.random.default_rng(seed)
    worst = dict.fromkeys(fs, 0.0)
    for _ in range(states):
        q = rng.uniform(-np.pi, np.pi, model.nq)
        v = rng.uniform(-2.0, 2.0, model.nq)
        M = pin.crba(model, data, q)
        g = pin.computeGeneralizedGravity(model, data, q)
        ref = {"M": np.triu(M) + np.triu(M, 1).T, "g": g,
               "C qd": pin.nonLinearEffects(model, data, q, v) - g}
        for k, f in fs.items():
            ours = np.array(f(*q, *v), float).reshape(ref[k].shape)
            scale = max(1.0, float(np.max(np.abs(ref[k]))))
            worst[k] = max(worst[k], float(np.max(np.abs(ours - ref[k]))) / scale)
    return worst


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    from .derive.errors import ElsyncError

    try:
        import pinocchio  # noqa: F401
    except ImportError:
        print("elsync check: error: pinocchio is not installed (pip install pin)",
              file=sys.stderr)
        return 2
    if args.states < 1:
        print("elsync check: error: --states must be >= 1", file=sys.stderr)
        return 2
    try:
        worst = compare(args.robot, args.unknown, args.states, args.seed)
    except (ElsyncError, ValueError) as exc:
        print(f"elsync check: error: {exc}", file=sys.stderr)
        return 2
    for k, e in worst.items():
        print(f"{k:>5}: worst relative error {e:.2e} over {args.states} states")
    ok = all(e <= args.tolerance for e in worst.values())
    print("agree" if ok else f"DISAGREE (tolerance {args.tolerance:g})")
    return 0 if ok else 1
