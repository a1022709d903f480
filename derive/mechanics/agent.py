"""An agent: one copy of a system's dynamics in its own symbols (q_i, qd_i, p_i).

Cross-agent terms (M_j M_i^-1, ...) and the network proofs need two agents of the same system
with separate parameter sets; their symbols carry the agent's tag as a suffix.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from ..exact.algebra import inverse
from .lagrange import Dynamics


def _renamed(symbol: sp.Symbol, tag: str) -> sp.Symbol:
    return sp.Symbol(f"{symbol.name}_{tag}", **symbol.assumptions0)


@dataclass(frozen=True)
class Agent:
    """Dynamics of agent ``tag``: q, qd (n), p (P), M (n x n), C (n x n), G (n x 1)."""

    tag: str
    q: tuple[sp.Symbol, ...]
    qd: tuple[sp.Symbol, ...]
    parameters: tuple[sp.Symbol, ...]
    M: sp.ImmutableMatrix
    C: sp.ImmutableMatrix
    G: sp.ImmutableMatrix
    renaming: dict[sp.Symbol, sp.Symbol]

    @property
    def n(self) -> int:
        """Degrees of freedom."""
        return len(self.q)

    def inverse(self) -> tuple[sp.ImmutableMatrix, sp.Expr]:
        """(A, d) with M^-1 = A / d."""
        return _inverse_cached(self.M)


_INVERSES: dict[sp.ImmutableMatrix, tuple[sp.ImmutableMatrix, sp.Expr]] = {}


def _inverse_cached(M: sp.ImmutableMatrix) -> tuple[sp.ImmutableMatrix, sp.Expr]:
    if M not in _INVERSES:
        _INVERSES[M] = inverse(M)
    return _INVERSES[M]


def agent(dyn: Dynamics, tag: str) -> Agent:
    """Copy ``dyn`` with every symbol suffixed by ``_<tag>`` (empty tag: the system's own)."""
    spec = dyn.spec
    symbols = spec.q + spec.qd + spec.parameters
    ren = {s: (_renamed(s, tag) if tag else s) for s in symbols}

    def sub(E: sp.ImmutableMatrix) -> sp.ImmutableMatrix:
        return sp.ImmutableMatrix(E.xreplace(ren))

    return Agent(
        tag,
        tuple(ren[s] for s in spec.q),
        tuple(ren[s] for s in spec.qd),
        tuple(ren[s] for s in spec.parameters),
        sub(dyn.M),
        sub(dyn.C),
        sub(dyn.G),
        ren,
    )


def cross_terms(leader: Agent, follower: Agent) -> dict[str, sp.Matrix]:
    """M_j M_i^-1, M_j M_i^-1 C_i and M_j M_i^-1 G_i for follower j of leader i (unsimplified)."""
    A, d = leader.inverse()
    L = follower.M * A / d
    return {"M2M1": L, "M2M1C1": L * leader.C, "M2M1G1": L * leader.G}
