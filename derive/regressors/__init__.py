"""Linear-in-parameters forms: the regressor factorization E = Theta* phi, the base parameters of
a Lagrangian written in physical parameters, and the estimate structures (which entries of each
Theta an agent adapts).
"""
