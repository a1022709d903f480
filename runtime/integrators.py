"""The runtime's integrators, read from their one home: the ``ELS_INTEGRATOR_TABLE`` of
``csrc/integrators.c`` (name, adaptive, step function, after-accept hook), in code order.

Scenario validation takes the names from here, the runtime passes an integrator's code (its
position) to ``els_create``, and :func:`check_library` compares this reading with the table the
compiled library reports (``els_integrator_count/name/adaptive``). Adding an integrator: one line
and one step function in ``csrc/integrators.c``, plus its test.

>>> names()
('dopri5', 'rk4')
>>> adaptive("dopri5"), adaptive("rk4"), code("rk4")
(True, False, 1)
"""

from __future__ import annotations

import ctypes
import functools
import re
from pathlib import Path

SOURCE = Path(__file__).resolve().parent / "csrc" / "integrators.c"
_ROW = re.compile(r"^\s*ELS_INTEGRATOR\((\w+), ([01]), (\w+), (\w+)\)", re.M)


@functools.cache
def table() -> tuple[tuple[str, bool], ...]:
    """(name, adaptive) of every integrator, in code order."""
    text = SOURCE.read_text()
    block = text[text.index("#define ELS_INTEGRATOR_TABLE"):]
    block = block[:block.index("\n\n")]
    rows = tuple((m.group(1), m.group(2) == "1") for m in _ROW.finditer(block))
    if not rows:
        raise RuntimeError(f"{SOURCE}: no ELS_INTEGRATOR rows in ELS_INTEGRATOR_TABLE")
    return rows


def names() -> tuple[str, ...]:
    """The integrator names, in code order."""
    return tuple(n for n, _ in table())


def code(name: str) -> int:
    """The code ``els_create`` takes for ``name`` (ValueError for an unknown one)."""
    return names().index(name)


def adaptive(name: str) -> bool:
    """Whether ``name`` controls its step by an error estimate (rtol/atol) or takes dt."""
    return dict(table())[name]


def check_library(lib: ctypes.CDLL) -> None:
    """Raise RuntimeError when the compiled library's table differs from :func:`table`."""
    lib.els_integrator_name.restype = ctypes.c_char_p
    got = tuple((lib.els_integrator_name(i).decode(), bool(lib.els_integrator_adaptive(i)))
                for i in range(lib.els_integrator_count()))
    if got != table():
        raise RuntimeError(f"the runtime library's integrators {got} differ from {SOURCE}'s "
                           f"{table()}")
