"""Rigid spacecraft, the paper's model (Section 4, eq. 46).

Euler-Poincare form: L = 1/2 omega^T J omega with the body rates omega = qd taken as the
generalized velocity and q = (phi, theta, psi) integrated as q' = omega ("all coordinates in the
body frame", the paper's simplification). J = diag(J_x, J_y, J_z) is unknown (kg m^2).
Torques in N m, angles in rad, rates in rad/s.
"""

import sympy as sp

DESCRIPTION = "rigid spacecraft, Euler's equations with q' = omega (paper, eq. 46)"
KIND = "euler_poincare"

q = sp.symbols("phi theta psi", real=True)
qd = sp.symbols("omega_x omega_y omega_z", real=True)
parameters = sp.symbols("J_x J_y J_z", positive=True)

_omega = sp.Matrix(qd)
lagrangian = (_omega.T * sp.diag(*parameters) * _omega)[0, 0] / 2

# Agent 1 of the paper's Table 1.
nominal = {parameters[0]: 0.02, parameters[1]: 0.04, parameters[2]: 0.04}
