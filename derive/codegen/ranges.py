"""C conditions of the ranges the proofs need, for the wrapper's checks and every parameter table
that holds the same gains and limits (the flight-software glue): rendered from one table."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Protocol


class Ranged(Protocol):
    """A member with a proved range (codegen.layout.Quantity, fsw.interface.Param)."""

    @property
    def name(self) -> str: ...

    @property
    def lower(self) -> float: ...

    @property
    def strict(self) -> bool: ...

    @property
    def upper(self) -> str | None: ...


def range_checks(members: Iterable[tuple[Ranged, bool]], access: Callable[[str, bool], str],
                 S: str) -> dict[str, list[str]]:
    """The C conditions of a struct's checks, from the members' ranges (the one home of what the
    proofs require), for (member, is an n-array) pairs; ``access(name, indexed)`` spells a
    member (``indexed``: its entry ``i``). ``finite`` (one per member), ``scalars`` and
    ``arrays`` (each true when the member is out of range; arrays indexed by ``i``)."""
    finite: list[str] = []
    scalars: list[str] = []
    arrays: list[str] = []
    for q, is_array in members:
        x = access(q.name, False)
        finite.append(f"!all_finite({x}, {S}_NQ)" if is_array else f"!is_finite({x})")
        v = access(q.name, is_array)
        conds = [f"!({v} {'>' if q.strict else '>='} {q.lower:g})"]
        if q.upper is not None:
            conds.append(f"!({v} < {access(q.upper, is_array)})")
        (arrays if is_array else scalars).extend(conds)
    return {"finite": finite, "scalars": scalars, "arrays": arrays}
