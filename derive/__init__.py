"""elsync derivation: from a system's Lagrangian to M, C, G, regressors and symbolic proofs."""

__version__ = "0.1.0"
