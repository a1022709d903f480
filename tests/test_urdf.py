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
     "link='a'/><child link='b'/><origin rpy='0.3 x 0'/></joint></robot>", "joint[j]/origin@rpy"),
    ("<robot name='x'><link name='a'/><link name='b'/><link name='c'/><joint name='j' "
     "type='revolute'><parent link='a'/><child link='b'/></joint><joint name='k' type='fixed'>"
     "<parent link='a'/><child link='c'/></joint></robot>", "link[a]"),  # a tree, not a chain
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
    for args, rc, said in ((["pendulum"], 2, "no equivalent robot"),
                           ([str(tmp_path / "none.urdf")], 2, "cannot read")):
        proc = subprocess.run([sys.executable, "-m", "elsync", "check", *args, "--against",
                               "pinocchio"], capture_output=True, text=True)
        assert proc.returncode == rc and said in proc.stderr, proc.stderr
        assert "Traceback" not in proc.stderr
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'")
    proc = subprocess.run([sys.executable, "-m", "elsync", "check", str(bad), "--against",
                           "pinocchio"], capture_output=True, text=True)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr


GENERAL = """<robot name="tilted">
  <link name="base"/>
  <link name="a"><inertial><origin xyz="0.1 0.02 0.05" rpy="0.2 0.5 -0.4"/><mass value="1.5"/>
    <inertia ixx="0.02" ixy="0.001" ixz="0.002" iyy="0.03" iyz="0.0015" izz="0.01"/></inertial>
  </link>
  <link name="b"><inertial><origin xyz="0.2 -0.01 0.03" rpy="-1.1 0.3 2.9"/><mass value="0.8"/>
    <inertia ixx="0.004" ixy="0.0002" ixz="0.0005" iyy="0.012" iyz="0.0001" izz="0.011"/>
  </inertial></link>
  <link name="c"><inertial><origin xyz="0.05 0 0.02" rpy="0 0 0.7"/><mass value="0.4"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.0015"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/>
    <origin xyz="0 0 0.1" rpy="0.3 -0.7 1.1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="continuous"><parent link="a"/><child link="b"/>
    <origin xyz="0.1 0.05 0.3" rpy="-1.57 0.25 3.1416"/><axis xyz="0 1 0"/></joint>
  <joint name="j3" type="prismatic"><parent link="b"/><child link="c"/>
    <origin xyz="0.3 0 0" rpy="0.05 -2.2 0.6"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>
"""


@pytest.mark.parametrize("unknown", ["masses", "all"])
def test_general_rpy_matches_pinocchio(tmp_path: Path, unknown: str) -> None:
    """Arbitrary rpy in joint and inertial origins (exact rational rotations), a continuous and a
    prismatic joint: M, C qd and g within 1e-9 of Pinocchio on the same file."""
    from elsync.check_cli import compare

    p = tmp_path / "tilted.urdf"
    p.write_text(GENERAL)
    worst = compare(p, unknown, states=6, seed=1)
    assert max(worst.values()) <= 1e-9, worst


def test_rational_rotations_are_exact_and_pinned() -> None:
    from elsync.derive.mechanics import exact_rotation as er

    rpy = [sp.Rational(3, 10), sp.Rational(-157, 100), sp.Rational(31416, 10000)]
    R = er.rpy_matrix(rpy)
    assert R.T * R == sp.eye(3) and R.det() == 1
    ref = pin.rpy.rpyToMatrix(*(float(a) for a in rpy))
    assert np.max(np.abs(np.array(R, float) - ref)) <= 1e-15
    # the same bits on every machine: the half-angle tangent of -1.57 is this rational
    assert er.cos_sin(sp.Rational(-157, 100)) == (
        sp.Rational(473840625954311, 595032942594576889),
        sp.Rational(-595032753928573440, 595032942594576889))
    # a file's decimal of a quarter turn is that quarter turn, exactly
    assert er.cos_sin(sp.Rational("1.5707963267948966")) == (0, 1)
    assert er.cos_sin(sp.Rational("-3.141592653589793")) == (-1, 0)
    assert er.cos_sin(sp.Integer(0)) == (1, 0)


@pytest.mark.parametrize("system", ["planar_arm2", "planar_arm3"])
def test_registered_arm_matches_its_urdf(system: str) -> None:
    """The hand-written Lagrangian of a registered arm against Pinocchio on the URDF the module
    declares (the same lengths and nominal parameters, x-z plane, joints about -y)."""
    from elsync.check_cli import compare_system

    worst = compare_system(system, states=10, seed=2)
    assert max(worst.values()) <= 1e-9, worst


WRONG = '''"""planar_arm2 with a wrong kinetic term, and the URDF of the right arm."""
from elsync.derive.systems._planar_arm import planar_arm, planar_arm_nominal_urdf

DESCRIPTION = "a wrong arm"
KIND = "lagrangian"
_f = planar_arm(2)
q, qd, parameters, nominal = _f["q"], _f["qd"], _f["parameters"], _f["nominal"]
lagrangian = _f["lagrangian"] + parameters[0] * qd[0] * qd[1] / 10
URDF = planar_arm_nominal_urdf("wrong_arm", 2)
'''


def test_a_wrong_lagrangian_disagrees(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    from elsync.check_cli import main

    wrong = tmp_path / "wrong_arm.py"
    wrong.write_text(WRONG)
    assert main([str(wrong), "--against", "pinocchio", "--states", "4"]) == 1
    out = capsys.readouterr().out
    assert "DISAGREE" in out
    right = tmp_path / "right_arm.py"
    right.write_text(WRONG.replace(" + parameters[0] * qd[0] * qd[1] / 10", ""))
    assert main([str(right), "--against", "pinocchio", "--states", "4"]) == 0
    assert "agree" in capsys.readouterr().out


@pytest.mark.parametrize("field, said", [
    ("URDF = 3", "must be the text of a URDF"),
    ("def URDF():\n    raise OSError('no such robot')", "raised OSError: no such robot"),
])
def test_a_bad_urdf_field_is_a_typed_error(tmp_path: Path, field: str, said: str) -> None:
    from elsync.derive import systems
    from elsync.derive.errors import SystemDefinitionError

    p = tmp_path / "bad_arm.py"
    p.write_text(WRONG.replace('URDF = planar_arm_nominal_urdf("wrong_arm", 2)', field))
    with pytest.raises(SystemDefinitionError, match=said):
        systems.load(str(p))


def test_an_inverse_with_many_digit_coefficients_is_balanced() -> None:
    """A URDF's many-digit decimals clear into det N ~ 1e49: the inverse's (A, d) moves that
    scale into A (powers of two), exactly: M A = d I, and every constant fits a float."""
    from elsync.derive.exact.determinant import inverse

    m1, m2, q = sp.symbols("m1 m2 q", positive=True)
    tiny = sp.Rational(26279, 10**17)
    M = sp.ImmutableMatrix([[m1 * sp.Rational(40827, 10**8) + m2 * tiny * sp.cos(q) ** 2,
                             m2 * sp.Rational(12675, 10**13) * sp.sin(q)],
                            [m2 * sp.Rational(12675, 10**13) * sp.sin(q),
                             m2 * sp.Rational(36421, 10**9)]])
    A, d = inverse(M)
    assert sp.expand(M * A - d * sp.eye(2)) == sp.zeros(2, 2)
    consts = [abs(float(n)) for e in (*A, d) for n in sp.sympify(e).atoms(sp.Rational)]
    assert max(consts) < 1e6 and min(c for c in consts if c) > 1e-12, (A, d)  # was 6.5e19


def test_a_vanishing_g_is_not_divided_by_its_noise() -> None:
    """scara2's g is 0 here (its 1.5707963267948966 is a quarter turn) and ~3e-16 in Pinocchio
    (6e-17 rad off): the error's scale is at least 1e-3 of the largest of M, C qd and g."""
    from elsync.check_cli import compare

    worst = compare(SCARA, "all", states=5, seed=0)
    assert max(worst.values()) <= 1e-9, worst
