"""Two-link planar arm in a vertical plane with gravity.

Relative joint angles q_1, q_2 (rad), links of known length 0.5 m. Unknown parameters (SI):
I_1, h_1 of link 1 (inertia about joint 1, first moment) and m_2, h_2, I_2 of link 2.
See ``_planar_arm.py`` for the kinematics; M depends on q_2.
"""

from ._planar_arm import planar_arm, planar_arm_nominal_urdf

DESCRIPTION = "two-link planar arm with gravity"
KIND = "lagrangian"

_fields = planar_arm(2)
q = _fields["q"]
qd = _fields["qd"]
parameters = _fields["parameters"]
lagrangian = _fields["lagrangian"]
nominal = _fields["nominal"]
LABELS = {"q": ["shoulder", "elbow"], "qd": ["shoulder rate", "elbow rate"]}
UNITS = {"q": ["rad", "rad"], "qd": ["rad/s", "rad/s"]}
# The same arm as a URDF (x-z plane, joints about -y):
# `elsync check planar_arm2 --against pinocchio`
# compares this Lagrangian with Pinocchio's algorithms on it.
URDF = planar_arm_nominal_urdf("planar_arm2", 2)
