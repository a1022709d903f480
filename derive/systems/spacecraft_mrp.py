"""Rigid spacecraft with exact attitude kinematics in modified Rodrigues parameters (MRP).

q = sigma (MRP, dimensionless), qd = sigma'. Body rates omega = T(sigma) sigma' with
T = 4 B(sigma)^T / (1 + sigma^T sigma)^2, the inverse of sigma' = B(sigma) omega / 4,
B = (1 - sigma^T sigma) I + 2 [sigma]x + 2 sigma sigma^T. L = 1/2 omega^T J omega,
J = diag(J_x, J_y, J_z) unknown (kg m^2). The generalized force is T^T times the body torque.
A genuine holonomic Euler-Lagrange system whose M(sigma) = T^T J T depends on q.
"""

import sympy as sp

DESCRIPTION = "rigid spacecraft, exact attitude in modified Rodrigues parameters"
KIND = "lagrangian"
LABELS = {"q": ["sigma_1", "sigma_2", "sigma_3"],
          "qd": ["sigma_1 rate", "sigma_2 rate", "sigma_3 rate"]}
UNITS = {"q": ["", "", ""], "qd": ["1/s", "1/s", "1/s"]}  # MRP are dimensionless

q = sp.symbols("sigma_1 sigma_2 sigma_3", real=True)
qd = sp.symbols("sigmadot_1 sigmadot_2 sigmadot_3", real=True)
parameters = sp.symbols("J_x J_y J_z", positive=True)

_s = sp.Matrix(q)
_s2 = (_s.T * _s)[0, 0]
_cross = sp.Matrix([[0, -_s[2], _s[1]], [_s[2], 0, -_s[0]], [-_s[1], _s[0], 0]])
_B = (1 - _s2) * sp.eye(3) + 2 * _cross + 2 * _s * _s.T
_omega = 4 * _B.T * sp.Matrix(qd) / (1 + _s2) ** 2
lagrangian = (_omega.T * sp.diag(*parameters) * _omega)[0, 0] / 2

nominal = {parameters[0]: 0.02, parameters[1]: 0.04, parameters[2]: 0.04}
