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
