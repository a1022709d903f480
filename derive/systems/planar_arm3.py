"""Three-link planar arm in a vertical plane with gravity, written in physical parameters.

Relative joint angles q_1, q_2, q_3 (rad), links of known length 0.5 m. Each link k has an unknown
mass m_k (kg), centre-of-mass distance c_k from its joint (m) and inertia Ic_k about its centre of
mass (kg m^2): 9 physical parameters entering through products (m c, I + m c^2). The derivation
regroups them into the base parameters that enter linearly
(``derive/regressors/base_parameters.py``; the mapping is in the report). M depends on q_2 and q_3.
"""

from ._planar_arm import planar_arm_physical, planar_arm_physical_urdf

DESCRIPTION = "three-link planar arm with gravity, physical parameters regrouped into base ones"
KIND = "lagrangian"

_fields = planar_arm_physical(3)
q = _fields["q"]
qd = _fields["qd"]
physical_parameters = _fields["physical_parameters"]
lagrangian = _fields["lagrangian"]
physical_nominal = _fields["physical_nominal"]
LABELS = {"q": ["shoulder", "elbow", "wrist"], "qd": ["shoulder rate", "elbow rate", "wrist rate"]}
UNITS = {"q": ["rad", "rad", "rad"], "qd": ["rad/s", "rad/s", "rad/s"]}
# The same arm as a URDF (x-z plane, joints about -y):
# `elsync check planar_arm3 --against pinocchio`
# compares this Lagrangian with Pinocchio's algorithms on it.
URDF = planar_arm_physical_urdf("planar_arm3", 3)
