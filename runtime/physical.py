"""Physical parameters of a generated system: the base-parameter map of its ``layout.json``.

A system written in physical parameters (``derive/regressors/base_parameters.py``) records in
``layout.json`` under ``physical_parameters`` each base parameter theta_k as a polynomial in the
physical ones: ``terms[theta_k] = [{"coeff": "p/q", "powers": {name: integer exponent}}]``. A
scenario agent may give its physical values instead of the base ones; they are mapped here.

The map is evaluated in exact rational arithmetic (:class:`fractions.Fraction`: every float is an
exact binary rational) and rounded once, so theta_k is the correctly rounded value of the exact
polynomial at the given floats: the same bits whatever the order of the terms, and the same
simulation as giving those base values directly. Nothing is parsed as an expression: the map is
plain data, type-checked on reading.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np

RATIONAL = re.compile(r"-?[0-9]{1,60}(/[0-9]{1,60})?")
MAX_TERMS = 4096
MAX_EXPONENT = 16


class LayoutMapError(ValueError):
    """``physical_parameters`` of a layout.json is malformed (the message names the item)."""


@dataclass(frozen=True)
class PhysicalMap:
    """theta = f(phi): base parameters as polynomials of the physical ones.

    Attributes:
        physical: physical parameter names (phi), in the system's order.
        base: base parameter names (theta), the plant's ``p`` order.
        terms: per base parameter, (coefficient, ((physical index, exponent), ...)) pairs;
            None when the map is not polynomial (then only base values can be given).
        expressions: theta_k as plain text (messages, figures).
    """

    physical: tuple[str, ...]
    base: tuple[str, ...]
    terms: tuple[tuple[tuple[Fraction, tuple[tuple[int, int], ...]], ...], ...] | None
    expressions: tuple[str, ...]

    def to_base(self, values: np.ndarray) -> np.ndarray:
        """(len(base),) base values, each correctly rounded, from (len(physical),) physical
        values (finite floats). Raises ValueError when the map is not polynomial, or a
        negative exponent meets a zero value."""
        if self.terms is None:
            raise ValueError("the base parameters are not polynomials of the physical ones")
        phi = [Fraction(float(v)) for v in values]
        out = []
        for poly in self.terms:
            acc = Fraction(0)
            for coeff, powers in poly:
                t = coeff
                for i, e in powers:
                    if e < 0 and phi[i] == 0:
                        raise ValueError(f"{self.physical[i]} = 0 appears with a negative power")
                    t *= phi[i] ** e
                acc += t
            out.append(float(acc))
        return np.array(out)


def parse(doc: Any, base: tuple[str, ...]) -> PhysicalMap | None:
    """The :class:`PhysicalMap` of layout.json's ``physical_parameters`` (None when null).

    Args:
        doc: the JSON value. base: the layout's ``parameters`` (must equal ``doc["base"]``).

    Raises:
        LayoutMapError: naming the malformed item.
    """
    if doc is None:
        return None
    if not isinstance(doc, dict):
        raise LayoutMapError("physical_parameters: expected an object or null")
    phys = doc.get("physical")
    if not isinstance(phys, list) or not phys or not all(
            isinstance(s, str) and 0 < len(s) < 200 for s in phys) or len(set(phys)) != len(phys):
        raise LayoutMapError("physical_parameters.physical: expected a list of distinct names")
    if doc.get("base") != list(base):
        raise LayoutMapError("physical_parameters.base: must equal the layout's parameters")
    if set(phys) & set(base):
        raise LayoutMapError("physical_parameters.physical: shares names with the parameters")
    exprs = doc.get("expressions")
    if not isinstance(exprs, dict) or not all(
            isinstance(exprs.get(b), str) and len(exprs[b]) < 4000 for b in base):
        raise LayoutMapError("physical_parameters.expressions: expected one string per base "
                             "parameter")
    terms = doc.get("terms")
    index = {name: i for i, name in enumerate(phys)}
    return PhysicalMap(tuple(phys), tuple(base),
                       None if terms is None else _terms(terms, base, index),
                       tuple(exprs[b] for b in base))


def _terms(terms: Any, base: tuple[str, ...], index: dict[str, int]) -> tuple:
    if not isinstance(terms, dict) or set(terms) != set(base):
        raise LayoutMapError("physical_parameters.terms: expected one entry per base parameter")
    out, count = [], 0
    for b in base:
        rows = terms[b]
        item = f"physical_parameters.terms.{b}"
        if not isinstance(rows, list):
            raise LayoutMapError(f"{item}: expected a list of terms")
        poly = []
        for k, row in enumerate(rows):
            count += 1
            if count > MAX_TERMS:
                raise LayoutMapError(f"{item}: more than {MAX_TERMS} terms in the map")
            if not isinstance(row, dict) or not isinstance(row.get("coeff"), str) \
                    or RATIONAL.fullmatch(row["coeff"]) is None \
                    or not isinstance(row.get("powers"), dict):
                raise LayoutMapError(f"{item}[{k}]: expected {{coeff: 'p/q', powers: {{...}}}}")
            try:
                coeff = Fraction(row["coeff"])
            except ZeroDivisionError:
                raise LayoutMapError(f"{item}[{k}].coeff: zero denominator") from None
            powers = []
            for name, e in row["powers"].items():
                if name not in index or isinstance(e, bool) or not isinstance(e, int) \
                        or not 0 < abs(e) <= MAX_EXPONENT:
                    raise LayoutMapError(f"{item}[{k}].powers.{name}: expected a physical "
                                         f"parameter with a non-zero integer exponent")
                powers.append((index[name], e))
            poly.append((coeff, tuple(powers)))
        out.append(tuple(poly))
    return tuple(out)
