"""Base parameters: regroup a Lagrangian written in physical parameters into the minimal set of
parameter combinations that enter it linearly.

L(x; phi) is expanded into terms f(phi) * X(x) (f a product of physical parameters, X a product of
state factors: q, qd, sin/cos). Collecting the distinct parameter products f_1 .. f_J and the
distinct state monomials X_1 .. X_K gives L = f^T A X with a rational J x K matrix A. With R the
reduced row echelon form of A (rank r rows) and B = A[:, pivots], A = B R, so

    L = theta^T (R X),   theta = B^T f   (r base parameters, each a named expression of phi).

The state monomials are first written in a basis of independent functions: the trigonometric
functions are expanded to single angles (cos(q1 - q2) = cos q1 cos q2 + sin q1 sin q2) and every
cos^2 is replaced by 1 - sin^2 (:func:`trig_normal`), so that sin^2 + cos^2 = 1 is used and
monomials s^a c^b with b <= 1 per angle remain; those are linearly independent as functions of
independent angles, velocities and positions. The rows of R are linearly independent, so no
smaller linear regrouping exists, and the regressor of L in theta has rank r (tests compare r
with the numerical rank of the regressor at random states). A term whose factor mixes parameters and
state (a parameter inside sin, m / (x + c)) has no finite regrouping: the error names it.
Known lengths and constants are numbers in L; a term without any parameter is refused (it would
be a known torque, not a regressor).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import sympy as sp

from ..errors import NotLinearInParametersError
from ..exact.algebra import expand
from .regressor import split_product

SCHEMA = "elsync.base_parameters/1"


@dataclass(frozen=True)
class BaseParameters:
    """The regrouping of a Lagrangian in physical parameters.

    Attributes:
        physical: the physical parameters phi (SymPy symbols, SI units).
        base: the base parameters theta_1 .. theta_r (new symbols).
        expressions: theta_k as expressions of phi (same order as ``base``).
        lagrangian: L written in ``base`` (linear in them).
        nominal: the physical nominal values (symbol -> exact rational), empty when unknown.
    """

    physical: tuple[sp.Symbol, ...]
    base: tuple[sp.Symbol, ...]
    expressions: tuple[sp.Expr, ...]
    lagrangian: sp.Expr
    nominal: dict[sp.Symbol, sp.Rational] = dataclasses.field(default_factory=dict)

    def to_base(self, values: dict[sp.Symbol, object]) -> dict[sp.Symbol, sp.Expr]:
        """Map physical values (symbol -> number, every physical parameter) to base values."""
        missing = [str(p) for p in self.physical if p not in values]
        if missing:
            raise KeyError(f"no value for physical parameter(s) {', '.join(missing)}")
        vals = {p: sp.nsimplify(values[p], rational=True) for p in self.physical}
        pairs = zip(self.base, self.expressions, strict=True)
        return {b: sp.nsimplify(e.xreplace(vals)) for b, e in pairs}

    def mapping(self) -> list[tuple[str, str]]:
        """(base name, expression in the physical parameters) pairs, for reports."""
        return [(str(b), sp.sstr(e)) for b, e in zip(self.base, self.expressions, strict=True)]

    def terms(self) -> dict[str, list[dict[str, Any]]] | None:
        """Each theta_k as a polynomial in the physical parameters, as plain data: base name ->
        [{"coeff": "p/q", "powers": {physical name: integer exponent}}] (sorted, so the text is
        deterministic). The runtime evaluates this form exactly (no expression is parsed).
        None when some theta_k is not a Laurent polynomial (e.g. sin of a parameter)."""
        names = {p: str(p) for p in self.physical}
        out: dict[str, list[dict[str, Any]]] = {}
        for b, e in zip(self.base, self.expressions, strict=True):
            rows = []
            for term in sp.Add.make_args(sp.expand(e)):
                coeff, rest = term.as_coeff_Mul()
                powers = {}
                for base, exp in rest.as_powers_dict().items():
                    if base == 1:
                        continue
                    if base not in names or not exp.is_Integer:
                        return None
                    powers[names[base]] = int(exp)
                if not coeff.is_Rational:
                    return None
                rows.append({"coeff": str(coeff), "powers": dict(sorted(powers.items()))})
            out[str(b)] = sorted(rows, key=lambda r: (sorted(r["powers"].items()), r["coeff"]))
        return out

    def document(self) -> dict[str, Any]:
        """The mapping as plain JSON data, the one form every output copies (``derivation.json``
        ``base_parameters``, ``layout.json`` ``physical_parameters``): physical and base names,
        each theta_k as plain text, LaTeX and :meth:`terms`, the physical nominal values and
        the base nominal values they map to (exact rationals as text)."""
        pairs = list(zip(self.base, self.expressions, strict=True))
        base_nominal = self.to_base(self.nominal) if self.nominal else {}
        return {
            "schema": SCHEMA,
            "physical": [str(p) for p in self.physical],
            "base": [str(b) for b in self.base],
            "expressions": {str(b): sp.sstr(e) for b, e in pairs},
            "latex": {str(b): sp.latex(e) for b, e in pairs},
            "terms": self.terms(),
            "physical_nominal": {str(p): str(v) for p, v in self.nominal.items()},
            "base_nominal": {str(b): str(v) for b, v in base_nominal.items()},
        }


def regroup(
    name: str, lagrangian: sp.Expr, physical: tuple[sp.Symbol, ...], prefix: str = "theta"
) -> BaseParameters:
    """Regroup ``lagrangian`` (in ``physical``) into base parameters ``prefix_1 .. prefix_r``.

    The monomials of L as written are used when they are independent functions (the compact
    form: cos(q2 + q3) stays), else those of :func:`trig_normal` (sin^2 + cos^2 = 1 used): the
    count is the rank either way (module docstring).

    Raises:
        NotLinearInParametersError: a term mixes parameters and state in one factor, or has no
            parameter at all.
    """
    plain = _regroup(name, lagrangian, physical, prefix, normal=False)
    normal = _regroup(name, lagrangian, physical, prefix, normal=True)
    return plain if len(plain.base) == len(normal.base) else normal


def _regroup(name: str, lagrangian: sp.Expr, physical: tuple[sp.Symbol, ...], prefix: str,
             normal: bool) -> BaseParameters:
    params = set(physical)
    coeff: dict[sp.Expr, dict[sp.Expr, sp.Rational]] = {}
    monomials: list[sp.Expr] = []
    expanded = expand(lagrangian)
    for term in sp.Add.make_args(trig_normal(expanded) if normal else expanded):
        split = split_product(term, params)
        if split is None:
            raise NotLinearInParametersError(
                name, term, "mixes parameters and state in one factor (no finite regrouping)"
            )
        p_part, x_part = split
        number, p_part = p_part.as_coeff_Mul()
        number2, x_part = x_part.as_coeff_Mul()
        if not x_part.free_symbols:
            continue  # a constant of L: no dynamics (L is defined up to an additive constant)
        if not p_part.free_symbols:
            raise NotLinearInParametersError(name, term, "holds no parameter (a known term)")
        row = coeff.setdefault(p_part, {})
        row[x_part] = row.get(x_part, sp.Integer(0)) + number * number2
        if x_part not in monomials:
            monomials.append(x_part)
    products = sorted(coeff, key=sp.default_sort_key)
    monomials.sort(key=sp.default_sort_key)
    A = sp.Matrix(
        len(products), len(monomials), lambda j, k: coeff[products[j]].get(monomials[k], 0)
    )
    R, pivots = A.rref()
    r = len(pivots)
    B = A[:, list(pivots)]
    R = R[:r, :]
    # Scale each theta_k so that its first physical product has coefficient 1 (numbers go to R).
    for k in range(r):
        lead = next(B[j, k] for j in range(B.rows) if B[j, k] != 0)
        B[:, k] = B[:, k] / lead
        R[k, :] = R[k, :] * lead
    f = sp.Matrix(products)
    theta = [sp.expand(e) for e in (B.T * f)]
    # Spelled like a system module's parameters (positive=True, else real=True): SymPy caches
    # equal symbols, so an equivalent but differently spelled symbol of the same name would leak
    # into later derivations' srepr (derivation.json) and break their byte-determinism.
    base = tuple(
        sp.Symbol(f"{prefix}_{k + 1}", positive=True)
        if theta[k].is_positive
        else sp.Symbol(f"{prefix}_{k + 1}", real=True)
        for k in range(r)
    )
    X = sp.Matrix(monomials)
    regrouped = sum((base[k] * (R[k, :] * X)[0, 0] for k in range(r)), sp.Integer(0))
    return BaseParameters(tuple(physical), base, tuple(theta), sp.expand(regrouped))


def trig_normal(expr: sp.Expr) -> sp.Expr:
    """``expr`` expanded with single-angle sin/cos only and no cos power above 1 (cos^2 ->
    1 - sin^2): a form in which sin^2 + cos^2 = 1 is used and equal functions have equal
    monomials. Expressions without trigonometric functions are returned expanded."""
    e = sp.expand(expr)
    if not e.atoms(sp.sin, sp.cos):
        return e
    e = sp.expand(sp.expand_trig(e))

    def reducible(x: sp.Basic) -> bool:
        return bool(x.is_Pow and isinstance(x.base, sp.cos) and x.exp.is_Integer and x.exp >= 2)

    while True:
        new = sp.expand(e.replace(reducible, lambda x: x.base ** (x.exp - 2) *
                                  (1 - sp.sin(x.base.args[0]) ** 2)))
        if new == e:
            return e
        e = new


@dataclass(frozen=True)
class Identifiability:
    """How many combinations of a system's parameters its Lagrangian can tell apart.

    Attributes:
        parameters: the parameters as given.
        rank: the number of independent combinations (the regressor's rank).
        hidden: directions dp of the parameters that leave L unchanged (each a dict parameter
            name -> rational), none when rank == len(parameters).
    """

    parameters: tuple[str, ...]
    rank: int
    hidden: tuple[dict[str, str], ...]

    def document(self) -> dict[str, Any]:
        """Plain JSON data (``derivation.json`` ``identifiability``)."""
        return {"parameters": list(self.parameters), "rank": self.rank,
                "identifiable": self.rank == len(self.parameters),
                "hidden_directions": [dict(h) for h in self.hidden]}


def identifiability(lagrangian: sp.Expr, parameters: tuple[sp.Symbol, ...]
                    ) -> Identifiability:
    """The rank of L in ``parameters`` (linear in them) over independent state functions
    (:func:`trig_normal`), and the parameter directions L cannot see: a user who gives linear
    but non-identifiable parameters is told which combinations cannot be told apart."""
    e = trig_normal(expand(lagrangian))
    rows: dict[sp.Symbol, dict[sp.Expr, sp.Expr]] = {p: {} for p in parameters}
    monomials: list[sp.Expr] = []
    for p in parameters:
        for term in sp.Add.make_args(sp.expand(e.coeff(p))):
            number, x = term.as_coeff_Mul()
            if not x.free_symbols:
                continue  # a constant of L: invisible in the dynamics
            rows[p][x] = rows[p].get(x, sp.Integer(0)) + number
            if x not in monomials:
                monomials.append(x)
    monomials.sort(key=sp.default_sort_key)
    A = sp.Matrix(len(parameters), len(monomials),
                  lambda j, k: rows[parameters[j]].get(monomials[k], 0))
    rank = A.rank()
    hidden = []
    for v in A.T.nullspace():
        scale = next(x for x in v if x != 0)
        hidden.append({str(p): str(x / scale) for p, x in zip(parameters, v, strict=True)
                       if x != 0})
    return Identifiability(tuple(str(p) for p in parameters), int(rank), tuple(hidden))


def from_module(name: str, module: object) -> tuple[object, BaseParameters] | None:
    """For a system module that declares ``physical_parameters`` (tuple of symbols) and
    ``physical_nominal`` (dict symbol -> number) instead of ``parameters`` / ``nominal``:
    a namespace with the base ``parameters``, the regrouped ``lagrangian`` and the mapped
    ``nominal`` (plus every other field as is), and the regrouping. None for other modules.

    Raises:
        SystemDefinitionError: malformed physical fields, or both parameter forms given.
        NotLinearInParametersError: no finite linear regrouping (names the term).
    """
    from types import SimpleNamespace

    from ..errors import SystemDefinitionError

    physical = getattr(module, "physical_parameters", None)
    if physical is None:
        return None
    if hasattr(module, "parameters") or hasattr(module, "nominal"):
        raise SystemDefinitionError(
            name, "physical_parameters", "replaces parameters/nominal: give one form, not both"
        )
    if not isinstance(physical, (tuple, list)) or not physical or not all(
        isinstance(p, sp.Symbol) for p in physical
    ):
        raise SystemDefinitionError(name, "physical_parameters", "must be a tuple of symbols")
    values = getattr(module, "physical_nominal", None)
    if not isinstance(values, dict):
        raise SystemDefinitionError(name, "physical_nominal", "must be a dict symbol -> number")
    if len(set(physical)) != len(physical):
        raise SystemDefinitionError(name, "physical_parameters", "repeats a symbol")
    missing = [str(p) for p in physical if p not in values]
    if missing:
        raise SystemDefinitionError(
            name, "physical_nominal", f"lacks a value for {', '.join(missing)}"
        )
    nominal = {p: _number(name, p, values[p]) for p in physical}
    lag = getattr(module, "lagrangian", None)
    if not isinstance(lag, sp.Expr):
        raise SystemDefinitionError(name, "lagrangian", "must be a SymPy expression")
    bp = dataclasses.replace(regroup(name, lag, tuple(physical)), nominal=nominal)
    clash = sorted({str(b) for b in bp.base} & {str(p) for p in physical})
    if clash:
        raise SystemDefinitionError(
            name, "physical_parameters", f"{clash[0]} is also the name of a base parameter "
            "(theta_1, theta_2, ...): rename the physical parameter"
        )
    fields = {
        k: getattr(module, k)
        for k in dir(module)
        if not k.startswith("__") and k not in ("physical_parameters", "physical_nominal")
    }
    fields.update(parameters=bp.base, lagrangian=bp.lagrangian, nominal=bp.to_base(nominal))
    return SimpleNamespace(**fields), bp


def _number(name: str, p: sp.Symbol, value: object) -> sp.Rational:
    """``value`` as an exact rational, or SystemDefinitionError naming ``physical_nominal``."""
    from ..errors import SystemDefinitionError

    try:
        v = sp.nsimplify(value, rational=True)
    except (sp.SympifyError, TypeError, ValueError):
        v = None
    if v is None or isinstance(value, bool) or not (v.is_Rational and v.is_finite):
        raise SystemDefinitionError(
            name, "physical_nominal", f"value of {p} is not a finite real number: {value!r}"
        )
    return v
