"""The form of the K_tau adaptation gain Lambda a system's proofs hold for.

The adaptive laws (21)/(39) adapt K_tau with K_tau' = Lambda s Delta_tau_ad^T, Lambda an n x n
positive gain. The paper takes Lambda = diag(lambda_1..n). Theorem 2's Lyapunov function weighs
the follower's K~_tau by M_i^-1 Lambda^-1, which is symmetric only when M_i^-1 and Lambda commute:
for a non-diagonal constant inertia (``spacecraft_full``) Theorem 2 fails with a non-scalar
diagonal Lambda and holds with Lambda = lambda I (docs/derivation.md, finding 8).

Forms (a system module declares ``LAMBDA_FORM``; default :data:`DEFAULT`):

- ``"diagonal"``: Lambda = diag(lambda_1, ..., lambda_n), every lambda_k > 0 (the paper).
- ``"scalar"``: Lambda = lambda I: the n entries lambda_k are one gain (all equal, > 0).

This module is the one home of the form names and of what each admits: the prover builds Lambda
from :func:`lambda_symbols` (:mod:`derive.proofs.closedloop`), the code generator writes the form
into ``layout.json`` (``gains[lambda].form``) and into the C library's gain check (a scalar-form
library returns ``<SYS>_E_GAIN`` when the ``lambda`` entries differ), and the runtime validates a
scenario's ``gains.Lambda`` with :func:`violation`. The C gains struct keeps n entries in both
forms (one ABI for every system); the kernels compute diag(lambda), which is lambda I on every
input the scalar form admits. Importing this module does not import SymPy.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from ..errors import ElsyncError

if TYPE_CHECKING:
    import sympy as sp

FORMS: tuple[str, ...] = ("diagonal", "scalar")
DEFAULT = "diagonal"
DESCRIPTIONS = {
    "diagonal": "Lambda = diag(lambda_1..n), each lambda_k > 0 (the paper)",
    "scalar": "Lambda = lambda I: every lambda_k equal, > 0",
}


class UnknownGainFormError(ElsyncError):
    """The requested Lambda form is not one of :data:`FORMS`."""

    def __init__(self, name: object) -> None:
        self.name = name
        self.known = list(FORMS)
        super().__init__(f"unknown Lambda form {name!r}; known forms: {', '.join(FORMS)}")


def check(name: object) -> str:
    """Return ``name`` if it is a known form, else raise :class:`UnknownGainFormError`."""
    if not isinstance(name, str) or name not in FORMS:
        raise UnknownGainFormError(name)
    return name


def lambda_symbols(form: str, n: int) -> sp.Matrix:
    """The n x 1 vector lam with Lambda = diag(lam) under ``form``: ``lambda_1..lambda_n``
    (diagonal) or n copies of the one symbol ``lambda_1`` (scalar); positive symbols.

    Raises:
        UnknownGainFormError: unknown ``form``.
    """
    import sympy as sp

    check(form)
    if form == "scalar":
        return sp.Matrix([sp.Symbol("lambda_1", positive=True)] * n)
    return sp.Matrix(sp.symbols(f"lambda_1:{n + 1}", positive=True))


def violation(form: str, lam: Sequence[float]) -> str | None:
    """Why the gain entries ``lam`` (n numbers, each already checked > 0) are not admitted by
    ``form``, or None when they are (scalar: every entry must equal the first, exactly).

    Raises:
        UnknownGainFormError: unknown ``form``.
    """
    check(form)
    if form == "scalar":
        for k, x in enumerate(lam):
            if x != lam[0]:
                return (f"entry {k} is {x!r} but entry 0 is {lam[0]!r}: this system is proved "
                        f"for {DESCRIPTIONS['scalar']} (give one number)")
    return None
