"""The paper's symbolic claims: the closed loop of both agents written once, the matching
conditions (Propositions 1 and 2), the cross-agent regressors and their checks, and the Lyapunov
identities of Theorems 1 and 2 decided in the exact ring.
"""
