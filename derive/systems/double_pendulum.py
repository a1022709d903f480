"""Double pendulum in absolute angles (the textbook form): two point masses on massless rods,
cos(theta1 - theta2) coupling in the kinetic energy, gravity on both."""

import sympy as sp

DESCRIPTION = "double pendulum in absolute angles, cos(theta1 - theta2) coupling"
theta1, theta2 = sp.symbols("theta1 theta2", real=True)
omega1, omega2 = sp.symbols("omega1 omega2", real=True)
q = (theta1, theta2)
qd = (omega1, omega2)
# (m1 + m2) l1^2, m2 l2^2, m2 l1 l2, (m1 + m2) l1, m2 l2: the combinations L is linear in
a, b, c, d, e = sp.symbols("a b c d e", positive=True)
parameters = (a, b, c, d, e)
g = sp.Rational(981, 100)
lagrangian = (a * omega1**2 / 2 + b * omega2**2 / 2 + c * omega1 * omega2 * sp.cos(theta1 - theta2)
              + d * g * sp.cos(theta1) + e * g * sp.cos(theta2))
# m1 = m2 = 1 kg, l1 = l2 = 1 m
nominal = {a: 2, b: 1, c: 1, d: 2, e: 1}
LABELS = {"q": ["theta1", "theta2"], "qd": ["omega1", "omega2"]}
UNITS = {"q": ["rad", "rad"], "qd": ["rad/s", "rad/s"]}
