"""Simple pendulum with gravity: the template for adding a system.

q is the angle from the downward vertical (rad), qd its rate (rad/s). The unknown parameters are
the mass/length combinations that enter the dynamics linearly:
theta_1 = m l^2 (inertia about the pivot, kg m^2) and theta_2 = m l (first moment, kg m).
L = 1/2 theta_1 qd^2 + theta_2 g cos(q), g = 9.81 m/s^2 known.

A system module defines only SymPy objects: DESCRIPTION, KIND, q, qd, parameters, lagrangian
(linear in the parameters) and nominal (a valid value per parameter).
"""

import sympy as sp

DESCRIPTION = "simple pendulum with gravity, unknown m l^2 and m l"
KIND = "lagrangian"

q = (sp.Symbol("q", real=True),)
qd = (sp.Symbol("qdot", real=True),)
parameters = sp.symbols("theta_1 theta_2", positive=True)

g = sp.Rational(981, 100)
lagrangian = parameters[0] * qd[0] ** 2 / 2 + parameters[1] * g * sp.cos(q[0])

# m = 1 kg, l = 0.5 m.
nominal = {parameters[0]: 0.25, parameters[1]: 0.5}
