"""Robots from URDF (issue 23): the symbolic M, C qd and g of a URDF's chain against Pinocchio on
the same file at random states; the system derives; malformed or unsupported files are typed
refusals naming the element."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from elsync.derive.mechanics import urdf
from elsync.derive.mechanics.lagrange import dynamics

ROOT = Path(__file__).resolve().parents[1]
ARM = ROOT / "tests" / "data" / "arm2_3d.urdf"      # yaw then pitch: gravity on the elbow
SCARA = ROOT / "tests" / "data" / "scara2.urdf"    # both axes vertical: derives in seconds
pin = pytest.importorskip("pinocchio")


def _numeric(spec, values: dict) -> tuple:
    dyn = dynamics(spec)
    args = (*spec.q, *spec.qd)
    M = sp.lambdify(args, dyn.M.xreplace(values), "numpy")
    Cqd = sp.lambdify(args, (dyn.C * sp.Matrix(spec.qd)).xreplace(values), "numpy")
    G = sp.lambdify(args, dyn.G.xreplace(values), "numpy")
    return M, Cqd, G


@pytest.mark.parametrize("path", [ARM, SCARA], ids=["arm2_3d", "scara2"])
@pytest.mark.parametrize("unknown", ["masses", "all"])
def test_urdf_dynamics_match_pinocchio(unknown: str, path: Path) -> None:
    spec = urdf.system(path, unknown=unknown)
    if spec.physical is not None:
        values = {b: e.xreplace(spec.physical.nominal) for b, e in
                  zip(spec.physical.base, spec.physical.expressions, strict=True)}
    else:
        values = dict(spec.nominal)
    M_f, Cqd_f, G_f = _numeric(spec, values)
    model = pin.buildModelFromXML(path.read_text())
    model.gravity.linear = np.array([0.0, 0.0, -9.81])
    data = model.createData()
    rng = np.random.default_rng(7)
    n = len(spec.q)
    assert model.nq == n == 2
    for _ in range(6):
        q, v = rng.uniform(-np.pi, np.pi, n), rng.uniform(-2.0, 2.0, n)
        M_pin = pin.crba(model, data, q)
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        g_pin = pin.computeGeneralizedGravity(model, data, q)
        c_pin = pin.nonLinearEffects(model, data, q, v) - g_pin
        for ours, ref in ((np.array(M_f(*q, *v), float), M_pin),
                          (np.array(Cqd_f(*q, *v), float).ravel(), c_pin),
                          (np.array(G_f(*q, *v), float).ravel(), g_pin)):
            scale = max(1.0, float(np.max(np.abs(ref))))
            assert np.max(np.abs(ours - ref)) <= 1e-10 * scale, (unknown, ours, ref)


def test_the_urdf_system_derives() -> None:
    import elsync

    der = elsync.derive(urdf.system(SCARA, unknown="masses"))
    assert der.spec.n == 2 and len(der.spec.parameters) == 3
    assert "regressor_M" not in der.failed()


@pytest.mark.parametrize("text, item", [
    ("<robot name='x'><link name='a'/></robot>", "robot"),
    ("<robot name='x'><link name='a'/><link name='b'/><joint name='j' type='floating'>"
     "<parent link='a'/><child link='b'/></joint></robot>", "joint[j]"),
    ("<robot name='x'><link name='a'/><link name='b'><inertial><mass value='1'/><inertia "
     "ixx='1' iyy='1' izz='1'/></inertial></link><joint name='j' type='revolute'><parent "
     "link='a'/><child link='b'/><origin rpy='0.3 0 0'/></joint></robot>", "joint[j]/origin@rpy"),
    ("<!DOCTYPE robot [<!ENTITY x 'y'>]><robot name='x'/>", "file"),
    ("<robot name='x'", "file"),
])
def test_unsupported_urdfs_are_typed_refusals(tmp_path: Path, text: str, item: str) -> None:
    p = tmp_path / "bad.urdf"
    p.write_text(text)
    with pytest.raises(urdf.URDFError) as exc:
        urdf.system(p)
    assert exc.value.item == item, exc.value


def test_elsync_check_against_pinocchio_cli(tmp_path: Path) -> None:
    import subprocess
    import sys

    ok = subprocess.run([sys.executable, "-m", "elsync", "check", str(ARM), "--against",
                         "pinocchio", "--states", "5"], capture_output=True, text=True)
    assert ok.returncode == 0 and "agree" in ok.stdout, ok.stderr
    worst = [float(ln.split()[-4]) for ln in ok.stdout.splitlines() if "worst" in ln]
    assert len(worst) == 3 and max(worst) < 1e-12
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'")
    proc = subprocess.run([sys.executable, "-m", "elsync", "check", str(bad), "--against",
                           "pinocchio"], capture_output=True, text=True)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
