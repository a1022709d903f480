"""The exact-arithmetic engine of the proofs: a sparse polynomial ring over QQ, its exact and
modular evaluation, determinants and fraction-free inverses, and the SymPy <-> SymEngine bridge.

Nothing here knows about mechanics or control: it decides polynomial identities.
"""
