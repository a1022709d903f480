"""Robots from a robot package (issue 23): the small serial chains of example-robot-data (a dev
dependency, its URDFs under ``cmeel.prefix/share/example-robot-data/robots/`` in site-packages)
through ``elsync check``'s comparison with Pinocchio: M, C qd and g within 1e-9 relative at random
states, continuous joints (Pinocchio's (cos, sin) coordinates) and general rpy included; and the
full pipeline on the package's double pendulum. Skipped, with the reason, without the package."""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

import pytest

pytest.importorskip("pinocchio")

MARKER = "double_pendulum_description/urdf/double_pendulum.urdf"
# Every serial chain of the package with at most 3 moving joints (example-robot-data 6.0.0; the
# others are trees, floating bases or larger arms).
CHAINS = [
    "double_pendulum_description/urdf/double_pendulum.urdf",
    "double_pendulum_description/urdf/double_pendulum_simple.urdf",
    "double_pendulum_description/urdf/double_pendulum_continuous.urdf",   # continuous joints
    "asr_twodof_description/urdf/TwoDofs.urdf",                           # rpy -1.57
    "finger_edu_description/robots/finger_edu.urdf",                      # 3 joints
    "borinot_description/urdf/borinot_flying_arm_2.urdf",                 # rpy 1.5708
]


def robots_folder() -> Path | None:
    """The package's ``robots`` folder, found through the distribution's file list (None: not
    installed)."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        return None
    for f in dist.files or ():
        if str(f).replace("\\", "/").endswith("/robots/" + MARKER):
            path = Path(str(dist.locate_file(f)))
            return path.parents[2] if path.is_file() else None
    return None


ROBOTS = robots_folder()
needs_package = pytest.mark.skipif(ROBOTS is None, reason="example-robot-data is not installed "
                                   "(pip install example-robot-data==6.0.0, the dev extra)")


@needs_package
@pytest.mark.parametrize("unknown", ["masses", "all"])
@pytest.mark.parametrize("rel", CHAINS, ids=[Path(c).stem for c in CHAINS])
def test_package_chain_matches_pinocchio(rel: str, unknown: str) -> None:
    from elsync.check_cli import compare

    assert ROBOTS is not None
    worst = compare(ROBOTS / rel, unknown, states=8, seed=3)
    assert set(worst) == {"M", "C qd", "g"}
    assert max(worst.values()) <= 1e-9, worst


@needs_package
def test_continuous_joints_are_two_pinocchio_coordinates() -> None:
    import pinocchio as pin

    assert ROBOTS is not None
    path = ROBOTS / CHAINS[2]
    model = pin.buildModelFromXML(path.read_text())
    assert (model.nq, model.nv) == (4, 2)  # what the check used to refuse


@needs_package
def test_package_double_pendulum_derives(tmp_path: Path) -> None:
    """The full pipeline (derivation, proofs, C in double and float, self-tests) on the package's
    double pendulum, through the command line (about 6 s): a complete tree. Leaders only, as
    planar_arm2: a double pendulum has no finite cross-agent regressor M2 M1^-1, so no follower
    law exists (the required checks fail; --allow-failed-checks, recorded)."""
    import json
    import time

    from elsync.cli import main

    assert ROBOTS is not None
    start = time.perf_counter()
    rc = main(["derive", str(ROBOTS / MARKER), "--out", str(tmp_path), "-q",
               "--allow-failed-checks"])
    seconds = time.perf_counter() - start
    tree = tmp_path / "double_pendulum"
    assert rc == 0, seconds
    manifest = json.loads((tree / "manifest.json").read_text())
    assert manifest["complete"] is True and manifest["library"] == "generated"
    assert manifest["files"] and all((tree / f).is_file() for f in manifest["files"])
    assert (tree / "double_pendulum_kernels_f32.c").is_file()  # float constants in range
    assert seconds < 120, seconds


def _dynamics_rank(urdf_text: str, states: int = 40, seed: int = 0,
                   columns: tuple[int, ...] | None = None) -> int:
    """The numerical rank of Pinocchio's joint-torque regressor (ten standard parameters per
    link: m, m c, the inertia about the link frame's origin) stacked over random states: the
    number of parameter combinations the dynamics can tell apart, an oracle independent of
    elsync's regrouping. ``columns``: only these of each link's ten (a model restricted to a
    subspace of the standard parameters)."""
    import numpy as np
    import pinocchio as pin

    model = pin.buildModelFromXML(urdf_text)
    data = model.createData()
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(states):
        q = pin.randomConfiguration(model, -np.pi * np.ones(model.nq), np.pi * np.ones(model.nq))
        v, a = rng.uniform(-2, 2, model.nv), rng.uniform(-2, 2, model.nv)
        rows.append(pin.computeJointTorqueRegressor(model, data, q, v, a))
    Y = np.vstack(rows)
    if columns is not None:
        Y = Y[:, [10 * k + c for k in range(Y.shape[1] // 10) for c in columns]]
    s = np.linalg.svd(Y, compute_uv=False)
    return int(np.sum(s > s[0] * 1e-10))


DATA = Path(__file__).resolve().parent / "data"


@pytest.mark.parametrize("where", ["data/arm2_3d.urdf", "data/scara2.urdf",
                                   *(f"erd/{c}" for c in CHAINS)],
                         ids=lambda w: Path(w).stem)
def test_base_parameters_are_as_many_as_the_dynamics_rank(where: str) -> None:
    """With every inertial parameter unknown (``all``), the regrouping yields exactly as many
    base parameters as Pinocchio's regressor has rank (before issue 23's fix, one more: a link
    whose height never changes put a constant m g z in L, a 'base parameter' without dynamics)."""
    from elsync.derive.mechanics import urdf

    kind, rel = where.split("/", 1)
    if kind == "erd" and ROBOTS is None:
        pytest.skip("example-robot-data is not installed")
    path = (DATA / Path(rel).name) if kind == "data" else ROBOTS / rel  # type: ignore[operator]
    spec = urdf.system(path, unknown="all")
    assert len(spec.parameters) == _dynamics_rank(path.read_text())


@pytest.mark.parametrize("name", ["planar_arm2", "planar_arm3"])
def test_the_planar_arms_base_parameters_match_the_dynamics_rank(name: str) -> None:
    """The shipped arms against Pinocchio on their declared equivalent URDF, restricted to the
    arms' model (each link's centre of mass on the link, the URDF's x; motion about the joint
    axis y: the columns m, m c_x and I_yy of Pinocchio's ten): planar_arm3's physical parameters
    regroup into rank-many base parameters; planar_arm2's given ones have rank 4 of 5 and
    --regroup makes them 4. On all ten columns the rank is higher (a centre of mass off the
    link's line is one more first moment per link), which the arms do not model."""
    from elsync.derive import systems
    from elsync.derive.mechanics.regroup import regrouped

    spec = systems.load(name)
    assert spec.urdf is not None
    rank = _dynamics_rank(spec.urdf, columns=(0, 1, 6))
    assert len(regrouped(spec).parameters) == rank < _dynamics_rank(spec.urdf)
