"""The precisions a generated library is built in: the one home of their names, files and flags.

``elsync derive SYSTEM --precision double|float|both`` chooses which builds a tree ships
(default ``both``); the choice is recorded in ``layout.json`` (``precisions``, the builds in
order) and in the manifest (``precision``), and every consumer reads it from there: the
generated Makefile and headers, the self-test, the simulation runtime (double), the flight loop
(SIL/PIL), the embedded gates and the flight-software glue.

- ``double``: ``<system>_kernels.c`` and ``lib<system>.a``; the header refuses
  ``-D<SYSTEM>_FLOAT32``. For systems whose float build is not accurate enough (the self-test's
  float rules fail) or targets with a double-precision FPU.
- ``float``: ``<system>_kernels_f32.c`` and ``lib<system>_f32.a`` only (single-precision FPUs).
  The self-test still compares the double kernels with the golden vectors bit for bit and the
  float build against them; it builds that double reference in its own temporary folder. The
  continuous-time simulation runtime needs the double build and refuses such a tree; the flight
  loop runs it in float.
- ``both``: the two.

>>> variants("both")
('double', 'float')
>>> kernels_file("pendulum", "float")
'pendulum_kernels_f32.c'
>>> defines("pendulum", "float")
['-DPENDULUM_FLOAT32']
>>> of_layout({})
('double', 'float')
"""

from __future__ import annotations

from collections.abc import Mapping

from .errors import PrecisionError

PRECISIONS = ("both", "double", "float")  # the choices of --precision, default first
DEFAULT = "both"
BUILDS = ("double", "float")  # a build's position is its order everywhere (files, Makefile)
_SUFFIX = {"double": "", "float": "_f32"}

__all__ = ["PRECISIONS", "DEFAULT", "BUILDS", "variants", "kernels_file", "archive",
           "defines", "of_layout", "require", "stem", "choice"]


def variants(precision: str) -> tuple[str, ...]:
    """The builds of the choice ``precision`` (one of :data:`PRECISIONS`), in order.

    Raises:
        PrecisionError: an unknown choice.
    """
    if precision not in PRECISIONS:
        raise PrecisionError("--precision", f"{precision!r}: expected one of "
                             f"{', '.join(PRECISIONS)}")
    return BUILDS if precision == "both" else (precision,)


def choice(builds: tuple[str, ...]) -> str:
    """The :data:`PRECISIONS` choice whose builds are ``builds`` (inverse of :func:`variants`)."""
    return "both" if tuple(builds) == BUILDS else builds[0]


def stem(name: str, build: str) -> str:
    """``name`` of ``build``'s file: ``name`` for double, ``name_f32`` for float."""
    return f"{name}{_SUFFIX[build]}"


def kernels_file(system: str, build: str) -> str:
    """The kernels' C source of ``build`` (``double`` or ``float``)."""
    return stem(f"{system}_kernels", build) + ".c"


def archive(system: str, build: str) -> str:
    """The static library the generated Makefile builds for ``build``."""
    return f"lib{stem(system, build)}.a"


def defines(system: str, build: str) -> list[str]:
    """The preprocessor flags that select ``build`` in the wrapper and kernels."""
    return [f"-D{system.upper()}_FLOAT32"] if build == "float" else []


def of_layout(doc: Mapping) -> tuple[str, ...]:
    """The builds a tree ships, from its ``layout.json`` document (trees written before the
    choice existed ship both)."""
    got = doc.get("precisions", list(BUILDS))
    if not isinstance(got, list) or not got or any(b not in BUILDS for b in got):
        raise PrecisionError("layout.json precisions", f"{got!r}: expected a non-empty list "
                             f"of {', '.join(BUILDS)}")
    return tuple(b for b in BUILDS if b in got)


def require(doc: Mapping, build: str, system: str, what: str) -> None:
    """Refuse to use ``build`` of a tree that does not ship it (``what`` names the user).

    Raises:
        PrecisionError: naming the tree's builds and the command that adds ``build``.
    """
    have = of_layout(doc)
    if build not in have:
        raise PrecisionError(system, f"{what} needs the {build} build, and this library was "
                             f"generated with --precision {choice(have)} (builds: "
                             f"{', '.join(have)}); derive it with --precision {build} or both")
