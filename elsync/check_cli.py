"""``elsync check ROBOT --against pinocchio``: the symbolic M(q), C(q, qd) qd and g(q) of a robot
against Pinocchio's algorithms at random states; prints the worst error of each, relative to its
largest entry over the states (at least 1e-3 of the largest of the three). Exit 0 when all are
within the tolerance, 1 when one is not, 2 on bad input.

ROBOT is a URDF file (its chain through ``elsync.derive.mechanics.urdf`` against Pinocchio on the
same file), or a registered system name or system module file that declares ``URDF``, an
equivalent robot (the module's own Lagrangian at its nominal parameters against Pinocchio on that
URDF: an independent check of a hand-written Lagrangian). A continuous joint is one coordinate
theta here and two, (cos theta, sin theta), in Pinocchio's q: each coordinate is mapped through
the joint's idx_q, nq and idx_v, and the comparison is over the nv velocities."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from .derive.errors import SystemDefinitionError

FLOOR = 1e-3  # an error's scale: at least FLOOR x the largest of M, C qd and g (compare_spec)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="elsync check", description=__doc__.split("\n\n")[0],
                                epilog=__doc__.split("\n\n")[1])
    p.add_argument("robot", help="a URDF file, or a system (registered name or module file) "
                   "declaring URDF")
    p.add_argument("--against", required=True, choices=["pinocchio"])
    p.add_argument("--unknown", default="masses", choices=["masses", "all"],
                   help="the unknown parameters of a URDF's symbolic model (default masses)")
    p.add_argument("--states", type=int, default=20, help="random states (default 20)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--tolerance", type=float, default=1e-9)
    return p


def _numeric(spec: Any) -> dict[str, Any]:
    """M, C qd and g of ``spec`` at its nominal parameters, as numpy functions of (q, qd)."""
    import sympy as sp

    from .derive.mechanics.lagrange import dynamics

    values = ({b: e.xreplace(spec.physical.nominal) for b, e in
               zip(spec.physical.base, spec.physical.expressions, strict=True)}
              if spec.physical is not None else dict(spec.nominal))
    dyn = dynamics(spec)
    args = (*spec.q, *spec.qd)
    return {"M": sp.lambdify(args, dyn.M.xreplace(values), "numpy"),
            "C qd": sp.lambdify(args, (dyn.C * sp.Matrix(spec.qd)).xreplace(values), "numpy"),
            "g": sp.lambdify(args, dyn.G.xreplace(values), "numpy")}


def _coordinates(model: Any, spec: Any, by_name: bool) -> list[tuple[int, int, int]]:
    """(idx_q, nq, idx_v) of the Pinocchio joint of each of ``spec.q``, in its order."""
    from .derive.mechanics.urdf import coordinate

    joints = [(model.names[i], model.joints[i]) for i in range(1, model.njoints)]
    if len(joints) != len(spec.q):
        raise SystemDefinitionError(spec.name, "URDF", f"has {len(joints)} movable joints in "
                                    f"Pinocchio, the system {len(spec.q)} coordinates")
    out = []
    for (name, j), q in zip(joints, spec.q, strict=True):
        if j.nv != 1 or j.nq not in (1, 2):
            raise SystemDefinitionError(spec.name, "URDF", f"joint {name!r} is a "
                                        f"{j.shortname()} (nq {j.nq}, nv {j.nv}): want one "
                                        "velocity")
        if by_name and str(q) != coordinate(name):
            raise SystemDefinitionError(spec.name, "URDF", f"Pinocchio's joint {name!r} is not "
                                        f"{q} (joint order differs)")
        out.append((j.idx_q, j.nq, j.idx_v))
    return out


def compare_spec(spec: Any, text: str, states: int, seed: int,
                 by_name: bool = False) -> dict[str, float]:
    """Worst error of ``spec``'s M, C qd and g (nominal parameters) against Pinocchio on the
    URDF ``text`` over ``states`` random states (angles in [-pi, pi], rates in [-2, 2]), each
    relative to the largest entry of Pinocchio's over the states (at least FLOOR x the largest
    of the three).
    ``by_name``: the spec's coordinates are ``q_<joint>`` of the URDF's joints (checked)."""
    import pinocchio as pin

    fs = _numeric(spec)
    try:
        model = pin.buildModelFromXML(text)
    except (RuntimeError, ValueError) as exc:
        raise SystemDefinitionError(spec.name, "URDF", f"Pinocchio refuses it: {exc}") from None
    model.gravity.linear = np.array([0.0, 0.0, -9.81])
    data = model.createData()
    coords = _coordinates(model, spec, by_name)
    rng = np.random.default_rng(seed)
    diff, size = dict.fromkeys(fs, 0.0), dict.fromkeys(fs, 0.0)
    for _ in range(states):
        theta = rng.uniform(-np.pi, np.pi, len(coords))
        rate = rng.uniform(-2.0, 2.0, len(coords))
        q, v = np.zeros(model.nq), np.zeros(model.nv)
        for (iq, nq, iv), th, r in zip(coords, theta, rate, strict=True):
            q[iq:iq + nq] = [th] if nq == 1 else [np.cos(th), np.sin(th)]
            v[iv] = r
        ours_v = [v[iv] for _, _, iv in coords]  # spec order
        M = pin.crba(model, data, q)
        g = pin.computeGeneralizedGravity(model, data, q)
        ref = {"M": np.triu(M) + np.triu(M, 1).T, "g": g,
               "C qd": pin.nonLinearEffects(model, data, q, v) - g}
        order = [iv for _, _, iv in coords]
        ref = {k: r[np.ix_(order, order)] if r.ndim == 2 else r[order] for k, r in ref.items()}
        for k, f in fs.items():
            ours = np.array(f(*theta, *ours_v), float).reshape(ref[k].shape)
            diff[k] = max(diff[k], float(np.max(np.abs(ours - ref[k]))))
            size[k] = max(size[k], float(np.max(np.abs(ref[k]))))
    # relative to the largest entry of the quantity over the states, at least 1e-3 of the
    # largest of the three (a quantity that vanishes up to rounding, as g of a chain with
    # vertical axes, is not divided by its noise)
    floor = FLOOR * max(size.values())
    return {k: diff[k] / max(size[k], floor) if max(size[k], floor) > 0 else diff[k] for k in fs}


def compare(path: Path, unknown: str, states: int, seed: int) -> dict[str, float]:
    """Worst relative error of the URDF at ``path``'s symbolic M, C qd and g over ``states``
    random states."""
    from .derive.mechanics import urdf

    spec = urdf.system(path, unknown=unknown)
    return compare_spec(spec, Path(path).read_text(encoding="utf-8", errors="replace"), states,
                        seed, by_name=True)


def compare_system(system: str, states: int, seed: int) -> dict[str, float]:
    """Worst relative error of the system's own M, C qd and g (a registered name or a module
    file) against Pinocchio on the URDF it declares."""
    from .derive import systems

    spec = systems.load(system)
    if spec.urdf is None:
        raise SystemDefinitionError(spec.name, "URDF", "is not declared: the system has no "
                                    "equivalent robot to check against")
    return compare_spec(spec, spec.urdf, states, seed)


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
        if args.robot.endswith(".urdf"):
            worst = compare(Path(args.robot), args.unknown, args.states, args.seed)
        else:
            worst = compare_system(args.robot, args.states, args.seed)
    except (ElsyncError, ValueError) as exc:
        print(f"elsync check: error: {exc}", file=sys.stderr)
        return 2
    for k, e in worst.items():
        print(f"{k:>5}: worst relative error {e:.2e} over {args.states} states")
    ok = all(e <= args.tolerance for e in worst.values())
    print("agree" if ok else f"DISAGREE (tolerance {args.tolerance:g})")
    return 0 if ok else 1
