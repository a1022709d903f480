"""elsync derivation: from a system's Lagrangian to M, C, G, regressors, symbolic proofs and a
self-tested C library.

The Python API (for scripts and notebooks; the command line ``elsync`` does the same)::

    import sympy as sp
    from elsync.derive import System, derive, generate

    th, w = sp.Symbol("th", real=True), sp.Symbol("w", real=True)
    a, b = sp.symbols("a b", positive=True)
    pend = System("my_pendulum", q=[th], qd=[w], parameters=[a, b],
                  lagrangian=a * w**2 / 2 + b * sp.Rational(981, 100) * sp.cos(th),
                  nominal={a: 0.25, b: 0.5}, labels={"q": ["angle"], "qd": ["rate"]},
                  units={"q": ["rad"], "qd": ["rad/s"]})
    der = derive(pend)                  # dynamics, regressors, every named check
    folder = generate(der, "my_out")    # my_out/my_pendulum/: report, C library, manifest

``derive`` also takes a registered name ("spacecraft") or a system module file ("my_arm.py").
"""

from __future__ import annotations

import sys
import types
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .version import __version__

__all__ = ["System", "derive", "generate", "__version__"]

if TYPE_CHECKING:
    from collections.abc import Callable

    from .derivation import Derivation
    from .mechanics.model import SystemSpec


def System(  # noqa: N802 - a constructor-like factory
    name: str,
    q: list[Any],
    qd: list[Any],
    parameters: list[Any] | None = None,
    lagrangian: object = None,
    nominal: dict[Any, Any] | None = None,
    *,
    physical_parameters: list[Any] | None = None,
    physical_nominal: dict[Any, Any] | None = None,
    kind: str = "lagrangian",
    description: str = "",
    labels: dict[str, Any] | None = None,
    units: dict[str, Any] | None = None,
    lambda_form: str = "diagonal",
) -> SystemSpec:
    """A validated system from keywords, the same contract as a ``derive/systems/*.py`` module.

    Args:
        name: C identifier ``[A-Za-z][A-Za-z0-9_]*`` (prefixes every C symbol, its upper-case
            form every macro; names the output folder).
        q, qd: n SymPy symbols each (coordinates; velocities, body rates for euler_poincare).
        parameters: the unknown constant parameters (SymPy symbols).
        lagrangian: L(q, qd; p), a SymPy expression linear in the parameters (or, with
            ``physical_parameters``, any products of them that regroup linearly).
        nominal: a valid value for every parameter (SI units).
        physical_parameters, physical_nominal: instead of ``parameters`` / ``nominal``: the
            physical parameters L is written in and their values; regrouped into base
            parameters (``derive/regressors/base_parameters.py``; the spec's ``physical`` keeps the
            map).
        kind: "lagrangian" or "euler_poincare".
        description: one line.
        labels, units: ``{"q": [n strings], "qd": [n strings]}`` (defaults q_k / qd_k and "").
        lambda_form: the form of the K_tau gain Lambda the proofs and the library use:
            "diagonal" (diag(lambda_k), the paper) or "scalar" (lambda I); see
            ``derive/mechanics/gain_form.py``.

    Raises:
        SystemNameError, SystemDefinitionError, NotLinearInParametersError: naming the
            offending field or term.
    """
    from .mechanics.model import spec_from_fields

    given = {"parameters": parameters, "nominal": nominal, "lagrangian": lagrangian,
             "physical_parameters": physical_parameters, "physical_nominal": physical_nominal}
    return spec_from_fields(
        name, DESCRIPTION=description or name, KIND=kind, q=q, qd=qd, LABELS=labels,
        UNITS=units, LAMBDA_FORM=lambda_form, **{k: v for k, v in given.items() if v is not None},
    )


def derive(
    system: SystemSpec | str, progress: Callable[[str], None] | None = None
) -> Derivation:
    """Derive M, C, G, the regressors and every named check of ``system`` (a :func:`System`, a
    registered name or a system module file). Pure: writes nothing."""
    from .derivation import derive as _derive
    from .mechanics.model import SystemSpec
    from .systems import load

    spec = system if isinstance(system, SystemSpec) else load(system)
    return _derive(spec, progress)


def generate(
    derivation: Derivation,
    out: str | Path,
    *,
    allow_failed_checks: bool = False,
    codegen: bool = True,
    force: bool = False,
    progress: Callable[[str], None] | None = None,
) -> Path:
    """Publish ``out/<system>/``: derivation report, C library (compiled and self-tested),
    manifest; in one atomic step, replacing only a folder elsync wrote. Returns the folder.

    Raises:
        ChecksFailedError: required checks failed and ``allow_failed_checks`` is False (the
            report is published, no C).
        OutputError, RunFailedError: see :func:`derive.pipeline.run`.
    """
    from . import pipeline

    spec = derivation.spec
    outcome = pipeline.run(spec, Path(out), allow_failed=allow_failed_checks, force=force,
                           codegen=codegen, progress=progress, derivation=derivation)
    return outcome.folder


class _CallableModule(types.ModuleType):
    """This package, callable: ``elsync.derive(system)`` is :func:`derive` (the package keeps
    its submodules: ``elsync.derive.codegen``...)."""

    def __call__(self, system: SystemSpec | str,
                 progress: Callable[[str], None] | None = None) -> Derivation:
        return derive(system, progress)


sys.modules[__name__].__class__ = _CallableModule
