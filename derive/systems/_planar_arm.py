"""Builder of n-link planar arms in a vertical plane (not a system itself; used by planar_arm2
and the derivation benchmark).

Joint angles q_k are relative (rad); link k has known length l_k (m) and the unknown constant
parameters, which enter the Lagrangian linearly: mass m_k (kg, k >= 2: link 1's mass never
enters), first moment h_k = m_k c_k about joint k (kg m) and inertia I_k about joint k (kg m^2).
Gravity g = 9.81 m/s^2 acts along -y.
"""

from __future__ import annotations

from typing import Any

import sympy as sp

G = sp.Rational(981, 100)


HALF = sp.Rational(1, 2)


def planar_arm(n: int, length: sp.Rational = HALF) -> dict[str, Any]:
    """Return the fields of an n-link planar arm system module (SymPy objects only)."""
    q = sp.symbols(f"q_1:{n + 1}", real=True)
    qd = sp.symbols(f"qdot_1:{n + 1}", real=True)
    masses = sp.symbols(f"m_2:{n + 1}", positive=True) if n > 1 else ()
    moments = sp.symbols(f"h_1:{n + 1}", positive=True)
    inertias = sp.symbols(f"I_1:{n + 1}", positive=True)
    rates = [sum(qd[: k + 1], sp.Integer(0)) for k in range(n)]  # absolute link rates
    absolute = [sum(q[: k + 1], sp.Integer(0)) for k in range(n)]  # absolute link angles

    def relative_cos(a: int, b: int) -> sp.Expr:
        """cos(phi_b - phi_a) written in the relative joint angles q_{a+1} .. q_b."""
        lo, hi = min(a, b), max(a, b)
        return sp.cos(sum(q[lo + 1 : hi + 1], sp.Integer(0)))

    kinetic = sp.Integer(0)
    potential = sp.Integer(0)
    for k in range(n):
        m = masses[k - 1] if k > 0 else sp.Integer(0)
        h, inertia = moments[k], inertias[k]
        # Joint k's origin o_k = sum_{a<k} l e_a:
        # |v_o|^2 = sum_ab l^2 phid_a phid_b cos(phi_a - phi_b),
        # v_o x e_k = sum_a l phid_a cos(phi_k - phi_a); T_k = 1/2 m |v_o|^2 + h phid_k (v_o x e_k)
        # + 1/2 I phid_k^2 and V_k = g (m y_o + h sin phi_k).
        vo2 = sum(
            (
                length**2 * rates[a] * rates[b] * relative_cos(a, b)
                for a in range(k)
                for b in range(k)
            ),
            sp.Integer(0),
        )
        vo_cross = sum((length * rates[a] * relative_cos(a, k) for a in range(k)), sp.Integer(0))
        kinetic += m * vo2 / 2 + h * rates[k] * vo_cross + inertia * rates[k] ** 2 / 2
        y_o = sum((length * sp.sin(absolute[a]) for a in range(k)), sp.Integer(0))
        potential += G * (m * y_o + h * sp.sin(absolute[k]))
    parameters = tuple(inertias[:1]) + tuple(moments[:1])
    for k in range(1, n):
        parameters += (masses[k - 1], moments[k], inertias[k])
    nominal: dict[sp.Symbol, float] = {}
    for p in parameters:
        name = str(p)
        nominal[p] = {"m": 1.0, "h": 0.25, "I": 1.0 / 12.0}[name[0]]
    return {
        "q": q,
        "qd": qd,
        "parameters": parameters,
        "lagrangian": sp.expand(kinetic - potential),
        "nominal": nominal,
    }


def planar_arm_physical(n: int, length: sp.Rational = HALF) -> dict[str, Any]:
    """The n-link arm in physical parameters: link k's mass m_k (kg), centre-of-mass distance c_k
    from joint k along the link (m) and inertia Ic_k about its centre of mass (kg m^2). Same
    kinematics as :func:`planar_arm` with h_k = m_k c_k and I_k = Ic_k + m_k c_k^2; the
    Lagrangian holds products of parameters and is regrouped into base parameters."""
    fields = planar_arm(n, length)
    m = sp.symbols(f"m_1:{n + 1}", positive=True)
    c = sp.symbols(f"c_1:{n + 1}", positive=True)
    Ic = sp.symbols(f"Ic_1:{n + 1}", positive=True)
    ren: dict[sp.Symbol, sp.Expr] = {}
    for p in fields["parameters"]:
        kind, index = str(p).split("_")
        k = int(index) - 1
        ren[p] = {"m": m[k], "h": m[k] * c[k], "I": Ic[k] + m[k] * c[k] ** 2}[kind]
    physical = tuple(x for k in range(n) for x in (m[k], c[k], Ic[k]))
    nominal: dict[sp.Symbol, sp.Rational] = {}
    for k in range(n):
        # A uniform rod of 1 kg and length l: c = l/2, Ic = l^2/12.
        nominal.update({m[k]: sp.Integer(1), c[k]: length / 2, Ic[k]: length**2 / 12})
    return {
        "q": fields["q"],
        "qd": fields["qd"],
        "physical_parameters": physical,
        "lagrangian": sp.expand(fields["lagrangian"].xreplace(ren)),
        "physical_nominal": nominal,
    }


def planar_arm_urdf(name: str, links: list[tuple[float, float, float]],
                    length: sp.Rational = HALF) -> str:
    """The URDF of the same arm (an independent description for ``elsync check``): link k is
    ``links[k] = (m_k, c_k, Ic_k)`` (mass, centre-of-mass distance from joint k along the link,
    inertia about the centre of mass). The module's vertical plane x-y (gravity -y) is the URDF's
    x-z plane (gravity -z): its y is the URDF's z and its z the URDF's -y, so the joints turn
    about -y (a positive q_k lifts the link from +x towards +z) and joint k + 1 sits at
    (l, 0, 0) in link k's frame. A thin rod's inertia: Ic about y and z, 0 about x."""
    parts = [f'<robot name="{name}">', '  <link name="base"/>']
    parent = "base"
    for k, (m, c, ic) in enumerate(links, start=1):
        x = repr(float(length)) if k > 1 else "0"
        parts += [
            f'  <joint name="joint{k}" type="revolute">',
            f'    <parent link="{parent}"/><child link="link{k}"/>',
            f'    <origin xyz="{x} 0 0" rpy="0 0 0"/><axis xyz="0 -1 0"/>',
            '    <limit lower="-3.2" upper="3.2" effort="100" velocity="100"/>',
            '  </joint>',
            f'  <link name="link{k}"><inertial>',
            f'    <origin xyz="{float(c)!r} 0 0" rpy="0 0 0"/><mass value="{float(m)!r}"/>',
            f'    <inertia ixx="0" ixy="0" ixz="0" iyy="{float(ic)!r}" iyz="0" '
            f'izz="{float(ic)!r}"/>',
            '  </inertial></link>',
        ]
        parent = f"link{k}"
    return "\n".join([*parts, "</robot>", ""])


def planar_arm_nominal_urdf(name: str, n: int, length: sp.Rational = HALF) -> str:
    """:func:`planar_arm_urdf` at :func:`planar_arm`'s nominal parameters: c_k = h_k / m_k and
    Ic_k = I_k - h_k^2 / m_k, with m_1 = 1 kg (link 1's mass never enters the dynamics)."""
    nominal = {str(p): float(v) for p, v in planar_arm(n, length)["nominal"].items()}
    links = []
    for k in range(1, n + 1):
        m, h, inertia = nominal.get(f"m_{k}", 1.0), nominal[f"h_{k}"], nominal[f"I_{k}"]
        links.append((m, h / m, inertia - h * h / m))
    return planar_arm_urdf(name, links, length)


def planar_arm_physical_urdf(name: str, n: int, length: sp.Rational = HALF) -> str:
    """:func:`planar_arm_urdf` at :func:`planar_arm_physical`'s nominal parameters."""
    nominal = {str(p): v for p, v in planar_arm_physical(n, length)["physical_nominal"].items()}
    return planar_arm_urdf(name, [(nominal[f"m_{k}"], nominal[f"c_{k}"], nominal[f"Ic_{k}"])
                                  for k in range(1, n + 1)], length)
