"""Estimate structures: which entries of each Theta_k an agent adapts.

A structure assigns to every estimate block Theta_k (n x m_k, the regressor of block k has m_k
rows) a 0/1 mask of the same shape. Masked-out entries of Theta_k are neither used in the control
law nor changed by the adaptive law (their rate is 0); K_tau (n x n) is never masked.

- ``"full"`` (the default): every entry of every Theta_k is adapted: the setting of the paper's
  Theorems 1 and 2 and of its spacecraft regressors (47)-(50) (see ``docs/derivation.md`` for how
  our merged base-parameter regressors map to the paper's columns).
- ``"masked"``: Remark 7: only the structural non-zeros of Theta_k* are adapted, i.e. the
  regressor's ``mask`` (one non-zero per column, see :mod:`derive.regressors.regressor`).

This module is the one home of the structures: their names, their codes (a structure's code is
its index in :data:`STRUCTURES`: the C enum ``<SYS>_STRUCTURE_<NAME>``, ``layout.json``'s
``structures`` list in code order, the runtime's ``els_create`` argument) and the rule giving a
structure's mask from a block's structural mask (:data:`RULES`). The prover
(:mod:`derive.proofs.lyapunov` via :mod:`derive.derivation`), the code generator (the masks tables
of ``<sys>_*_mask_init``, ``layout.json``), the reports and the runtime (through ``layout.json``)
read it. For code generation the mask can also be a matrix of symbols (:func:`mask_symbols`): the
mask is then kernel data and the same expressions serve every structure.

Adding a structure: one entry in :data:`RULES` and :data:`DESCRIPTIONS` (at the end: codes stay
stable), plus its test; the proofs run per structure, the C library gets its enum value and mask
tables, scenarios may select it.
"""

from __future__ import annotations

from collections.abc import Callable

import sympy as sp

from ..errors import ElsyncError
from .regressor import Regressor

# structure -> its mask of a block from the block's structural 0/1 mask (rows x m)
RULES: dict[str, Callable[[sp.MatrixBase], sp.MatrixBase]] = {
    "full": lambda structural: sp.ones(*structural.shape),
    "masked": lambda structural: sp.Matrix(structural),
}
STRUCTURES: tuple[str, ...] = tuple(RULES)  # in code order
DEFAULT = "full"
DESCRIPTIONS = {
    "full": "every entry of every Theta_k adapted (the paper's Theorems 1-2, eqs. 47-50)",
    "masked": "only the structural non-zeros of Theta_k* adapted (Remark 7)",
}


class UnknownStructureError(ElsyncError):
    """The requested estimate structure is not one of :data:`STRUCTURES`."""

    def __init__(self, name: object) -> None:
        self.name = name
        self.known = list(STRUCTURES)
        super().__init__(
            f"unknown estimate structure {name!r}; known structures: {', '.join(STRUCTURES)}"
        )


def check(name: object) -> str:
    """Return ``name`` if it is a known structure, else raise :class:`UnknownStructureError`."""
    if not isinstance(name, str) or name not in STRUCTURES:
        raise UnknownStructureError(name)
    return name


def mask(structure: str, reg: Regressor, rows: int) -> sp.ImmutableMatrix:
    """The rows x m 0/1 mask of ``reg``'s estimate under ``structure``.

    Args:
        structure: "full" or "masked".
        reg: an existing regressor (``reg.phi`` set); m = ``reg.m`` (0 gives an empty mask).
        rows: n, the rows of Theta (degrees of freedom).

    Raises:
        UnknownStructureError: unknown ``structure``.
        ValueError: the regressor has no form (``reg.phi`` is None).
    """
    check(structure)
    if reg.phi is None:
        raise ValueError(f"regressor {reg.name} has no Theta* phi form: {reg.reason}")
    if reg.m == 0:
        return sp.ImmutableMatrix(sp.zeros(rows, 0))
    return sp.ImmutableMatrix(RULES[structure](sp.Matrix(reg.mask)))


def code(structure: str) -> int:
    """The structure's code (its index in :data:`STRUCTURES`)."""
    return STRUCTURES.index(check(structure))


def pattern(structure: str, structural: sp.MatrixBase | list) -> list[int]:
    """Column-major 0/1 list of a block's mask under ``structure``, from the block's structural
    mask (a matrix, or rows as lists)."""
    m = RULES[check(structure)](sp.Matrix(structural))
    return [int(m[r, c]) for c in range(m.cols) for r in range(m.rows)]


def masks(
    structure: str, regs: dict[str, Regressor], blocks: tuple[tuple[str, str], ...], rows: int
) -> dict[str, sp.ImmutableMatrix]:
    """Block key -> mask for ``blocks`` ((key, regressor name) pairs, e.g.
    :data:`derive.proofs.closedloop.LEADER_BLOCKS`)."""
    return {key: mask(structure, regs[name], rows) for key, name in blocks}


def mask_symbols(key: str, rows: int, cols: int) -> sp.ImmutableMatrix:
    """rows x cols matrix of real symbols ``mask_<key>_<r>_<c>`` (the mask as kernel data)."""
    return sp.ImmutableMatrix(rows, cols, lambda r, c: sp.Symbol(f"mask_{key}_{r}_{c}", real=True))


def count(m: sp.MatrixBase) -> int:
    """Number of adapted entries of a 0/1 mask."""
    return int(sum(int(v) for v in m))
