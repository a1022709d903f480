"""Typed readers for scenario values: each returns a checked Python/numpy value or raises the
runtime's typed error naming the item (``scenario``, ``item``). Used by runtime.scenario.

Every reader accepts any Python object (a parsed TOML table or a caller's dict) and never lets a
TypeError, OverflowError or RecursionError escape.
"""

from __future__ import annotations

import math
import re
import reprlib
from typing import Any

import numpy as np

from .errors import ParameterError, ScenarioError, VectorLengthError

NAME = re.compile(r"[A-Za-z0-9_-]+")
_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxstring, _REPR.maxother, _REPR.maxlist = 3, 40, 40, 6


def short(v: Any) -> str:
    """A bounded repr of ``v`` (depth 3, 40 characters per string) for error messages."""
    try:
        return _REPR.repr(v)
    except Exception:  # noqa: BLE001 - a hostile __repr__ must not escape as a traceback
        return f"<{type(v).__name__}>"


def plain_name(sc: str, item: str, v: Any) -> str:
    """A scenario/campaign name: ``[A-Za-z0-9_-]+`` (it becomes a folder name)."""
    if not isinstance(v, str) or NAME.fullmatch(v) is None or len(v) > 128:
        raise ScenarioError(sc, item, f"must be a plain name [A-Za-z0-9_-]+ (at most 128 "
                            f"characters), got {short(v)}")
    return v


def num(sc: str, item: str, v: Any, default: float | None = None, *, finite: bool = True,
        cls: type[ParameterError] = ParameterError) -> float:
    """A real number (int or float, not bool); ``default`` when None (required if no default);
    ``finite``: NaN and +-inf are refused."""
    if v is None:
        if default is None:
            raise cls(sc, item, "required")
        return default
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise cls(sc, item, f"expected a number, got {short(v)}")
    try:
        x = float(v)
    except OverflowError:
        raise cls(sc, item, f"number out of range: {short(v)}") from None
    if finite and not math.isfinite(x):
        raise cls(sc, item, f"must be finite, got {x}")
    return x


def positive(sc: str, item: str, v: Any, default: float | None = None, *,
             cls: type[ParameterError] = ParameterError) -> float:
    """A finite number > 0."""
    x = num(sc, item, v, default, cls=cls)
    if not x > 0:
        raise cls(sc, item, f"must be finite and > 0, got {x}")
    return x


def integer(sc: str, item: str, v: Any, default: int, lo: int, hi: int) -> int:
    """An integer in [lo, hi]; a float is accepted only when it is integral (``1e6``)."""
    if v is None:
        return default
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ParameterError(sc, item, f"expected an integer, got {short(v)}")
    if isinstance(v, float) and not (math.isfinite(v) and v.is_integer()):
        raise ParameterError(sc, item, f"expected an integer, got {v}")
    k = int(v)
    if not lo <= k <= hi:
        raise ParameterError(sc, item, f"must be in [{lo}, {hi}], got {k}")
    return k


def boolean(sc: str, item: str, v: Any, default: bool) -> bool:
    """``true`` / ``false`` only (the string "false" is an error, not a truthy value)."""
    if v is None:
        return default
    if not isinstance(v, bool):
        raise ScenarioError(sc, item, f"expected true or false, got {short(v)}")
    return v


def string(sc: str, item: str, v: Any, default: str, max_len: int = 10_000) -> str:
    """A string of at most ``max_len`` characters."""
    if v is None:
        return default
    if not isinstance(v, str):
        raise ScenarioError(sc, item, f"expected a string, got {short(v)}")
    if len(v) > max_len:
        raise ScenarioError(sc, item, f"longer than {max_len} characters")
    return v


def choice(sc: str, item: str, v: Any, default: str, allowed: tuple[str, ...]) -> str:
    """One of ``allowed``."""
    if v is None:
        return default
    if not isinstance(v, str) or v not in allowed:
        raise ScenarioError(sc, item, f"one of {', '.join(map(repr, allowed))}, got {short(v)}")
    return v


def vec(sc: str, item: str, v: Any, n: int, default: float | None = None, *,
        cls: type[ParameterError] = ParameterError) -> np.ndarray:
    """A finite n-vector: a list of n numbers, or one number for every entry."""
    if isinstance(v, (list, tuple)):
        if len(v) != n:
            raise VectorLengthError(sc, item, f"expected {n} entries, got {len(v)}")
        return np.array([num(sc, f"{item}[{i}]", x, cls=cls) for i, x in enumerate(v)])
    return np.full(n, num(sc, item, v, default, cls=cls))


def table(sc: str, where: str, d: Any, allowed: set[str]) -> dict:
    """``d`` is a table whose keys are all in ``allowed``."""
    if not isinstance(d, dict):
        raise ScenarioError(sc, where or "scenario", f"expected a table, got {short(d)}")
    extra = sorted(short(k) if not isinstance(k, str) else k for k in set(d) - allowed)
    if extra:
        raise ScenarioError(sc, f"{where}.{extra[0]}" if where else extra[0],
                            f"unknown key (allowed: {', '.join(sorted(allowed))})")
    return d
