"""Typed errors of code generation and of the generated library's self-test."""

from __future__ import annotations

from ..errors import ElsyncError


class CodegenError(ElsyncError):
    """The derivation cannot be turned into C (missing regressor, unsupported expression, ...)."""


class SelftestError(ElsyncError):
    """The generated library failed its self-test (compile, symbols, example or back-to-back).

    Attributes:
        stage: "compile", "symbols", "example", "golden" or "float".
        detail: compiler output or the first mismatching entry.
    """

    def __init__(self, folder: object, stage: str, detail: str) -> None:
        self.folder = folder
        self.stage = stage
        self.detail = detail
        super().__init__(f"self-test of {folder} failed at {stage}: {detail}")
