"""Rigid spacecraft with a full symmetric constant inertia (6 unknown parameters).

Euler-Poincare form like ``spacecraft.py``: L = 1/2 omega^T J omega with the body rates omega = qd
as the generalized velocity and q' = omega. J = [[J_xx, J_xy, J_xz], [J_xy, J_yy, J_yz],
[J_xz, J_yz, J_zz]] (kg m^2) is constant and unknown, products of inertia included. Torques in
N m, angles in rad, rates in rad/s. Remark 7's masks do not keep the theorems for a non-diagonal
M: this system needs the ``full`` estimate structure. Theorem 2 weighs the follower's K~_tau by
M_i^-1 Lambda^-1, symmetric for a non-diagonal M_i only when Lambda = lambda I: the proofs, the
C library and the runtime use the ``scalar`` form of Lambda (docs/derivation.md, finding 8).
"""

import sympy as sp

DESCRIPTION = "rigid spacecraft with a full symmetric inertia, Euler's equations, q' = omega"
KIND = "euler_poincare"
# Lambda = lambda I (derive/mechanics/gain_form.py); diag(lambda_k) fails Theorem 2
LAMBDA_FORM = "scalar"

q = sp.symbols("phi theta psi", real=True)
qd = sp.symbols("omega_x omega_y omega_z", real=True)
J_xx, J_yy, J_zz = sp.symbols("J_xx J_yy J_zz", positive=True)
J_xy, J_xz, J_yz = sp.symbols("J_xy J_xz J_yz", real=True)
parameters = (J_xx, J_yy, J_zz, J_xy, J_xz, J_yz)

_J = sp.Matrix([[J_xx, J_xy, J_xz], [J_xy, J_yy, J_yz], [J_xz, J_yz, J_zz]])
_omega = sp.Matrix(qd)
lagrangian = (_omega.T * _J * _omega)[0, 0] / 2

# Agent 1 of the paper's Table 1 with small products of inertia (positive definite).
nominal = {J_xx: 0.02, J_yy: 0.04, J_zz: 0.04, J_xy: 0.002, J_xz: -0.001, J_yz: 0.003}
LABELS = {"q": ["phi", "theta", "psi"], "qd": ["omega_x", "omega_y", "omega_z"]}
UNITS = {"q": ["rad", "rad", "rad"], "qd": ["rad/s", "rad/s", "rad/s"]}
