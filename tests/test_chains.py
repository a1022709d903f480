"""Whatever form a user writes a chain in, derivation and every check end in a result or a typed
refusal, never a traceback (issue 23): point masses on planar chains of revolute and prismatic
joints, absolute or relative angles, the Lagrangian expanded or not, random known lengths.
The textbook double pendulum in absolute angles is a shipped system."""

from __future__ import annotations

import sympy as sp
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from elsync.derive.derivation import derive
from elsync.derive.errors import ElsyncError
from elsync.derive.mechanics.model import spec_from_fields

G = sp.Rational(981, 100)


def chain(joints: list[str], absolute: bool, lengths: list[sp.Rational], form: str,
          bodies: str = "points"):
    """The fields of a planar chain: joint k revolute ('R', an angle) or prismatic ('P', a
    length along the previous link's direction); ``bodies`` "points" (a point mass m_k at the
    joint's end) or "links" (rigid links: mass m_k at the link's middle and an inertia I_k about
    it, turning with the link). The masses (and inertias) are the unknown parameters: L is
    linear in them."""
    n = len(joints)
    q = sp.symbols(f"q1:{n + 1}", real=True)
    qd = sp.symbols(f"v1:{n + 1}", real=True)
    m = sp.symbols(f"m1:{n + 1}", positive=True)
    inertia = sp.symbols(f"I1:{n + 1}", positive=True) if bodies == "links" else ()
    t = sp.Symbol("t", real=True)
    x = y = sp.Integer(0)
    heading = sp.Integer(0)
    kinetic = potential = sp.Integer(0)
    for k, kind in enumerate(joints):
        qt = sp.Function(f"f{k}")(t)
        if kind == "R":
            heading = qt if absolute else heading + qt
            step = lengths[k] * sp.cos(heading), lengths[k] * sp.sin(heading)
        else:
            step = qt * sp.cos(heading), qt * sp.sin(heading)
        share = sp.Rational(1, 2) if bodies == "links" and kind == "R" else 1
        cx, cy = x + share * step[0], y + share * step[1]  # the body's centre of mass
        x, y = x + step[0], y + step[1]
        vx, vy = sp.diff(cx, t), sp.diff(cy, t)
        kinetic += m[k] * (vx**2 + vy**2) / 2
        if inertia:
            kinetic += inertia[k] * sp.diff(heading, t) ** 2 / 2
        potential += m[k] * G * cy
    subs = {}
    for k in range(n):
        f = sp.Function(f"f{k}")(t)
        subs[sp.Derivative(f, t)] = qd[k]
    lag = (kinetic - potential).subs(subs)
    lag = lag.subs({sp.Function(f"f{k}")(t): q[k] for k in range(n)})
    if form == "expanded":
        lag = sp.expand_trig(sp.expand(lag))
    elif form == "simplified":  # the textbook form: cos(q1 - q2), sin^2 + cos^2 = 1 used
        lag = sp.collect(sp.expand(sp.trigsimp(sp.expand(lag))), list(m))
    params = (*m, *inertia)
    return {"DESCRIPTION": "generated chain", "q": q, "qd": qd, "parameters": params,
            "lagrangian": lag, "nominal": {p: 1 for p in params}}


@settings(max_examples=8, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(joints=st.lists(st.sampled_from("RP"), min_size=1, max_size=2), absolute=st.booleans(),
       lengths=st.lists(st.integers(1, 4), min_size=2, max_size=2),
       form=st.sampled_from(["raw", "expanded", "simplified"]),
       bodies=st.sampled_from(["points", "links"]))
@example(joints=["R", "R"], absolute=True, lengths=[2, 2], form="simplified",
         bodies="points")  # cos(q1 - q2)
@example(joints=["P", "R"], absolute=False, lengths=[2, 3], form="expanded",
         bodies="points")  # a cart pendulum
@example(joints=["R", "R"], absolute=False, lengths=[1, 3], form="raw", bodies="links")
def test_any_chain_derives_or_is_refused_typed(joints, absolute, lengths, form, bodies) -> None:
    if "R" not in joints:
        joints = [*joints, "R"]
    fields = chain(joints, absolute, [sp.Rational(x, 2) for x in lengths] + [1, 1], form,
                   bodies)
    try:
        spec = spec_from_fields("chain", **fields)
        der = derive(spec)
    except ElsyncError:
        return  # a typed refusal naming the item is a valid answer
    assert set(der.checks) and all(c.holds in (True, False, None) for c in der.checks.values())


def test_the_double_pendulum_in_absolute_angles_derives(derived) -> None:
    """sin/cos of a difference of coordinates (SymEngine writes sin(t1 - t2) as
    -sin(-t1 + t2)): it crashed with an AttributeError before issue 23."""
    der = derived("double_pendulum")
    assert der.regressors["M"].exists and der.regressors["C"].exists
    assert not der.regressors["M2M1"].exists  # det M mixes parameters and state
    assert der.checks["M_symmetric"].holds is True
    assert der.checks["skew_Mdot_minus_2C"].holds is True
