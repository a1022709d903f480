"""Robots from URDF (issue 23): the symbolic Lagrangian of a serial chain from a URDF's joints,
link frames and inertias, as a system the pipeline derives, regroups, proves and generates.

Supported: revolute, continuous and prismatic joints (fixed joints are merged into their
parent's frame), ``origin`` and ``axis`` with rational coordinates and any ``rpy`` angles (exact
rational rotations, :mod:`.exact_rotation`: quarter turns exact, other angles through a rational
half-angle tangent, exactly orthogonal, the same on every machine), one chain
from the root link (a link with two movable child joints is refused). Gravity: 9.81 m/s^2 along
-z of the root frame (the URDF convention). Nothing in the file is executed: it is parsed with
``xml.etree`` (no external entities) after a size check.

Unknown parameters (``unknown=``):

- ``"masses"``: one per link, its mass m_k, with the link's shape fixed (centre of mass and the
  inertia per unit mass as in the file): L is linear in the masses;
- ``"all"``: the ten standard parameters per link (m, m c about the link frame, the inertia
  about the link frame origin), regrouped into base parameters by the derivation.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import sympy as sp

from ..errors import SystemDefinitionError
from ..regressors.base_parameters import trig_normal
from .exact_rotation import rpy_matrix

MAX_BYTES = 2_000_000
G = sp.Rational(981, 100)
MODES = ("masses", "all")


class URDFError(SystemDefinitionError):
    """A URDF this loader cannot take; names the element."""

    def __init__(self, source: str, item: str, why: str) -> None:
        self.item = item
        super(SystemDefinitionError, self).__init__(f"{source}: {item}: {why}")


@dataclass(frozen=True)
class _Joint:
    name: str
    kind: str
    parent: str
    child: str
    xyz: sp.Matrix
    rot: sp.Matrix
    axis: sp.Matrix


def _num(src: str, item: str, text: str) -> sp.Rational:
    try:
        return sp.Rational(text.strip())
    except (TypeError, ValueError):
        raise URDFError(src, item, f"{text!r} is not a number") from None


def _vec(src: str, item: str, text: str | None, default: str = "0 0 0") -> list[sp.Rational]:
    parts = (text or default).split()
    if len(parts) != 3:
        raise URDFError(src, item, f"expected 3 numbers, got {text!r}")
    return [_num(src, item, p) for p in parts]


def _origin(src: str, item: str, el: ET.Element | None) -> tuple[sp.Matrix, sp.Matrix]:
    if el is None:
        return sp.zeros(3, 1), sp.eye(3)
    return (sp.Matrix(_vec(src, f"{item}/origin@xyz", el.get("xyz"))),
            rpy_matrix(_vec(src, f"{item}/origin@rpy", el.get("rpy"))))


def _axis_rot(axis: sp.Matrix, q: sp.Symbol) -> sp.Matrix:
    """Rotation by q about the unit vector ``axis`` (Rodrigues)."""
    k = sp.Matrix([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return sp.eye(3) + sp.sin(q) * k + (1 - sp.cos(q)) * k * k


def _ident(name: str) -> str:
    out = re.sub(r"[^A-Za-z0-9_]", "_", name)
    return out if out[:1].isalpha() else f"j_{out}"


def coordinate(joint: str) -> str:
    """The name of the coordinate of the URDF joint named ``joint`` (``q_<joint>``)."""
    return f"q_{_ident(joint)}"


def _parse(path: Path) -> tuple[str, dict[str, ET.Element], list[_Joint]]:
    src = path.name
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise URDFError(src, "file", f"cannot read: {exc.strerror or exc}") from None
    if len(data) > MAX_BYTES:
        raise URDFError(src, "file", f"larger than {MAX_BYTES} bytes")
    if b"<!DOCTYPE" in data or b"<!ENTITY" in data:
        raise URDFError(src, "file", "DOCTYPE/ENTITY declarations are refused")
    try:
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        raise URDFError(src, "file", f"not XML: {exc}") from None
    if root.tag != "robot":
        raise URDFError(src, root.tag, "the root element must be <robot>")
    links = {el.get("name", ""): el for el in root.findall("link")}
    joints = []
    for el in root.findall("joint"):
        name, kind = el.get("name", "?"), el.get("type", "?")
        item = f"joint[{name}]"
        if kind not in ("revolute", "continuous", "prismatic", "fixed"):
            raise URDFError(src, item, f"type {kind!r} is not supported (revolute, continuous, "
                            "prismatic, fixed)")
        parent, child = el.find("parent"), el.find("child")
        if parent is None or child is None:
            raise URDFError(src, item, "needs <parent link=...> and <child link=...>")
        xyz, rot = _origin(src, item, el.find("origin"))
        ax = el.find("axis") if kind != "fixed" else None  # a fixed joint's axis is unused
        axis = sp.Matrix(_vec(src, f"{item}/axis", ax.get("xyz") if ax is not None else None,
                              "1 0 0"))
        norm = sp.sqrt(sum(a * a for a in axis))
        if norm == 0:
            raise URDFError(src, f"{item}/axis", "zero axis")
        joints.append(_Joint(_ident(name), kind, parent.get("link", ""), child.get("link", ""),
                             xyz, rot, axis / norm))
    return src, links, joints


def _chain(src: str, links: dict[str, ET.Element], joints: list[_Joint]) -> tuple[str, list]:
    children = {j.child for j in joints}
    roots = [n for n in links if n not in children]
    if len(roots) != 1:
        raise URDFError(src, "robot", f"expected one root link, found {roots}")
    by_parent: dict[str, list[_Joint]] = {}
    for j in joints:
        for end in (j.parent, j.child):
            if end not in links:
                raise URDFError(src, f"joint[{j.name}]", f"link {end!r} is not defined")
        by_parent.setdefault(j.parent, []).append(j)
    order, link = [], roots[0]
    while link in by_parent:
        nxt = by_parent[link]
        if len(nxt) > 1:
            raise URDFError(src, f"link[{link}]", "more than one child joint: not a serial "
                            "chain (trees are not supported yet)")
        order.append(nxt[0])
        link = nxt[0].child
    return roots[0], order


def _inertial(src: str, link: ET.Element) -> tuple[sp.Rational, sp.Matrix, sp.Matrix] | None:
    el = link.find("inertial")
    if el is None:
        return None
    item = f"link[{link.get('name')}]/inertial"
    m_el, i_el = el.find("mass"), el.find("inertia")
    if m_el is None or i_el is None:
        raise URDFError(src, item, "needs <mass> and <inertia>")
    m = _num(src, f"{item}/mass", m_el.get("value", ""))
    ii = {k: _num(src, f"{item}/inertia@{k}", i_el.get(k, "0"))
          for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
    inertia = sp.Matrix([[ii["ixx"], ii["ixy"], ii["ixz"]], [ii["ixy"], ii["iyy"], ii["iyz"]],
                         [ii["ixz"], ii["iyz"], ii["izz"]]])
    xyz, rot = _origin(src, item, el.find("origin"))
    return m, xyz, rot * inertia * rot.T  # inertia about the COM, axes of the link frame


def lagrangian_fields(path: Path, unknown: str = "masses") -> dict:
    """The system fields (``spec_from_fields`` keywords) of the URDF at ``path``."""
    if unknown not in MODES:
        raise URDFError(Path(path).name, "unknown", f"{unknown!r}: expected one of {MODES}")
    src, links, joints = _parse(Path(path))
    root, order = _chain(src, links, joints)
    movable = [j for j in order if j.kind != "fixed"]
    if not movable:
        raise URDFError(src, "robot", "no movable joint")
    q = [sp.Symbol(f"q_{j.name}", real=True) for j in movable]  # = coordinate(URDF name)
    qd = [sp.Symbol(f"qd_{j.name}", real=True) for j in movable]
    R, p = sp.eye(3), sp.zeros(3, 1)
    w = sp.zeros(3, 1)        # angular velocity of the current frame, root axes
    v = sp.zeros(3, 1)        # velocity of the current frame's origin, root axes
    T_sum, V_sum = sp.Integer(0), sp.Integer(0)
    params, nominal = [], {}
    k = 0
    for j in order:
        p_new = p + R * j.xyz
        v = v + w.cross(R * j.xyz)
        R = R * j.rot
        if j.kind in ("revolute", "continuous"):
            axis_w = R * j.axis
            R = R * _axis_rot(j.axis, q[k])
            w = w + axis_w * qd[k]
            k += 1
        elif j.kind == "prismatic":
            axis_w = R * j.axis
            p_new = p_new + axis_w * q[k]
            v = v + w.cross(axis_w * q[k]) + axis_w * qd[k]  # the slide turns with the frame
            k += 1
        p = p_new
        inert = _inertial(src, links[j.child])
        if inert is None:
            continue
        m0, c, Ic = inert
        lname = _ident(j.child)
        rc = R * c
        vc = v + w.cross(rc)
        wl = R.T * w      # angular velocity in link axes
        if unknown == "masses":
            m = sp.Symbol(f"m_{lname}", positive=True)
            params.append(m)
            nominal[m] = m0
            per_mass = Ic / m0 if m0 != 0 else Ic
            T_sum += m * (vc.dot(vc) / 2 + (wl.T * per_mass * wl)[0] / 2)
            V_sum += m * G * (p + rc)[2]
        else:
            m = sp.Symbol(f"m_{lname}", positive=True)
            mc = [sp.Symbol(f"mc{a}_{lname}", real=True) for a in "xyz"]
            names = ("xx", "xy", "xz", "yy", "yz", "zz")
            io = {n_: sp.Symbol(f"I{n_}_{lname}", real=True) for n_ in names}
            Io = sp.Matrix([[io["xx"], io["xy"], io["xz"]], [io["xy"], io["yy"], io["yz"]],
                            [io["xz"], io["yz"], io["zz"]]])
            mcv = sp.Matrix(mc)
            T_sum += (m * v.dot(v) / 2 + v.dot(w.cross(R * mcv))
                      + (wl.T * Io * wl)[0] / 2)
            V_sum += G * (m * p[2] + (R * mcv)[2])
            Io0 = Ic + m0 * (c.dot(c) * sp.eye(3) - c * c.T)  # parallel axis: about the origin
            vals = [m0, *(m0 * c), Io0[0, 0], Io0[0, 1], Io0[0, 2], Io0[1, 1], Io0[1, 2],
                    Io0[2, 2]]
            syms = [m, *mc, *(io[n_] for n_ in names)]
            params += syms
            nominal.update(dict(zip(syms, vals, strict=True)))
    if not params:
        raise URDFError(src, "robot", "no link below the root has an <inertial>")
    # sin^2 + cos^2 = 1 used (cos^2 -> 1 - sin^2): M of a chain holds no spurious dependence on
    # the angles (sin(q1)^2 + cos(q1)^2 of a first joint), which the proofs' normal forms, with
    # sin and cos as independent generators, would otherwise carry through M's inverse
    L = trig_normal(T_sum - V_sum)
    fields = {"DESCRIPTION": f"{src}: serial chain from {root}, {len(q)} joints "
                             f"({', '.join(j.name for j in movable)}), unknown: {unknown}",
              "KIND": "lagrangian", "q": q, "qd": qd, "lagrangian": L}
    if unknown == "masses":
        fields.update(parameters=params, nominal=nominal)
    else:
        fields.update(physical_parameters=params, physical_nominal=nominal)
    return fields


def system(path: Path, name: str | None = None, unknown: str = "masses"):
    """The system of the URDF at ``path`` (named after the file unless ``name``)."""
    from .model import spec_from_fields

    f = lagrangian_fields(path, unknown)
    return spec_from_fields(name or _ident(Path(path).stem), **f)
