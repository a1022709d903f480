"""Typed errors raised by elsync. Each names the offending item."""

from __future__ import annotations


class ElsyncError(Exception):
    """Base class of every error elsync raises on bad input."""


class UnknownSystemError(ElsyncError):
    """The requested system name is not in `derive/systems/`."""

    def __init__(self, name: str, known: list[str]) -> None:
        self.name = name
        self.known = known
        super().__init__(f"unknown system {name!r}; known systems: {', '.join(known)}")


class SystemDefinitionError(ElsyncError):
    """A system module lacks a required field or a field has the wrong type or shape."""

    def __init__(self, system: str, field: str, why: str) -> None:
        self.system = system
        self.field = field
        super().__init__(f"system {system!r}: field {field!r} {why}")


class NotLinearInParametersError(ElsyncError):
    """The Lagrangian is not linear in the declared parameters."""

    def __init__(self, system: str, term: object, why: str) -> None:
        self.system = system
        self.term = term
        super().__init__(
            f"system {system!r}: Lagrangian is not linear in its parameters: term {term} {why}"
        )


class NotPositiveDefiniteError(ElsyncError):
    """The inertia matrix is not positive definite at the nominal parameters."""

    def __init__(self, system: str, item: str, why: str) -> None:
        self.system = system
        self.item = item
        super().__init__(f"system {system!r}: M is not positive definite: {item}: {why}")


class NoFiniteFactorizationError(ElsyncError):
    """A matrix has no finite linear-in-parameters form sum_k theta_k(p) E_k(q, qd)."""

    def __init__(self, matrix: str, entry: tuple[int, int], factor: object) -> None:
        self.matrix = matrix
        self.entry = entry
        self.factor = factor
        super().__init__(
            f"{matrix}: entry {entry} has no finite linear-in-parameters form: "
            f"factor {factor} mixes parameters and state"
        )


class ChecksFailedError(ElsyncError):
    """Code generation refused: required symbolic checks failed or were undecided."""

    def __init__(self, system: str, failed: list[str], missing: list[str] | None = None,
                 leaders_only: bool = False, fix: str | None = None) -> None:
        self.system = system
        self.failed = failed
        self.missing = list(missing or [])  # regressors code generation cannot form, with why
        # True: only cross-agent regressors are missing, one provably: the override generates a
        # leaders-only library (no follower law).
        self.leaders_only = leaders_only
        self.outcome: object | None = None  # the pipeline's Outcome (report published)
        if leaders_only:
            hint = (
                f"the follower law cannot exist: it needs the regressor(s) "
                f"{', '.join(self.missing)}; pass --allow-failed-checks to generate a "
                f"leaders-only library (no follower side; the override is recorded)"
            )
        elif self.missing:
            hint = (
                f"no C library can be generated, not even with --allow-failed-checks: the laws "
                f"need the regressor(s) {', '.join(self.missing)}; see the report"
            )
        elif fix:
            hint = f"known fix: {fix}; or pass --allow-failed-checks to generate anyway (recorded)"
        else:
            hint = "pass --allow-failed-checks to generate anyway; the override is recorded"
        super().__init__(
            f"system {system!r}: required checks did not hold: {', '.join(failed)} ({hint})"
        )


class SystemNameError(ElsyncError):
    """A system name cannot be used: it prefixes every C symbol and names the output folder."""

    def __init__(self, name: str, why: str) -> None:
        self.name = name
        super().__init__(f"system name {name!r} {why}")


class SystemFileError(ElsyncError):
    """A system module file cannot be used: not a Python file, or it fails to import.

    Attributes:
        path: the offending file; line: the line of the error in it (None when unknown).
    """

    def __init__(self, path: object, why: str, line: int | None = None) -> None:
        self.path = path
        self.line = line
        where = f"{path}:{line}" if line is not None else f"{path}"
        super().__init__(f"system module {where}: {why}")


class PrecisionError(ElsyncError):
    """A precision (``--precision``, a build of a generated library) that is not one of the
    choices, or that the library does not ship (:mod:`derive.precision`)."""

    def __init__(self, item: str, why: str) -> None:
        self.item = item
        super().__init__(f"{item}: {why}")


class OutputError(ElsyncError):
    """An output folder cannot be written or replaced (not elsync's, not a folder, read-only,
    disk full, ...). Nothing published was changed."""

    def __init__(self, path: object, why: str) -> None:
        self.path = path
        super().__init__(f"output {path}: {why}")


class RunFailedError(ElsyncError):
    """Generation, compilation or self-test failed; the previously published tree is unchanged.

    Attributes:
        report: where the failed run's outputs (its derivation report) were put, or None.
    """

    def __init__(self, system: str, cause: BaseException, report: object | None) -> None:
        self.system = system
        self.cause = cause
        self.report = report
        kept = f"; its outputs are in {report}" if report is not None else ""
        super().__init__(
            f"system {system!r}: {cause}\n(the previously published tree is unchanged{kept})"
        )
