"""The system specification a `derive/systems/<name>.py` module provides, and its validation.

A system module defines plain SymPy objects at module level:

- ``DESCRIPTION``: one line of text.
- ``KIND``: ``"lagrangian"`` (holonomic, L(q, qd; p)) or ``"euler_poincare"`` (rigid body on
  SO(3) with body rates qd = omega taken as the generalized velocity, as in the paper).
- ``q``, ``qd``: tuples of n SymPy symbols (coordinates in rad or m, velocities in rad/s or m/s).
- ``parameters``: tuple of the unknown constant parameters p (SymPy symbols).
- ``lagrangian``: L, a SymPy expression, linear in ``parameters`` (J).
- ``nominal``: dict parameter -> number, a physically valid parameter set (SI units) used for
  numeric cross-checks and as the default truth in simulation.
- ``LABELS`` (optional): ``{"q": [n strings], "qd": [n strings]}``, display names of the
  coordinates and velocities (defaults ``q_1 ... q_n`` and ``qd_1 ... qd_n``; either key may be
  left out).
- ``UNITS`` (optional): ``{"q": [n strings], "qd": [n strings]}``, their units (default ``""``).
- ``LAMBDA_FORM`` (optional): the form of the K_tau gain Lambda the proofs, the C library and the
  runtime use: ``"diagonal"`` (Lambda = diag(lambda_k), the paper; default) or ``"scalar"``
  (Lambda = lambda I), see :mod:`derive.mechanics.gain_form`.
- ``physical_parameters`` + ``physical_nominal`` (optional, instead of ``parameters`` and
  ``nominal``): the Lagrangian is written in physical parameters (products such as m c^2 allowed)
  and regrouped into base parameters (``derive/regressors/base_parameters.py``);
  ``SystemSpec.physical`` keeps the mapping.
- ``URDF`` (optional): an equivalent robot, the text of a URDF (or a function of no argument
  returning it) whose dynamics equal the module's Lagrangian at its nominal parameters, joints in
  the order of ``q`` (gravity -z); ``elsync check SYSTEM --against pinocchio`` compares them.

The system name (the module's file name) prefixes every generated C symbol (``<name>_...``),
its upper-case form every macro (``<NAME>_...``), and it names the output folder: it must be a C
identifier ``[A-Za-z][A-Za-z0-9_]*`` of at most 40 characters, without a double underscore or a
trailing one (``<name>_x`` would hold ``__``; a leading underscore is reserved to the
implementation), that is not a C keyword, not a function-name prefix the C library reserves
(``str``/``mem``/``wcs``/``is``/``to`` + lower-case letter, a ``_t`` suffix), not a standard or
predefined macro in either case (``errno``, ``NULL``, ``EOF``, ``linux``, ...: the runtime pastes
the name and its upper-case form as macro arguments) and whose macro prefix ``<NAME>_`` is not
reserved by a header the library includes (``FP_``, ``MATH_``, ``TIME_``). Two systems in one
output folder may not differ only by case (``derive.publish.staging.check_case``).

A system module is Python by design: it is the user's own code and runs when it is loaded.
Scenarios, by contrast, are data and never execute.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType, SimpleNamespace
from typing import TYPE_CHECKING, Any, Literal, cast

import sympy as sp

from ..errors import SystemDefinitionError, SystemNameError
from . import gain_form

if TYPE_CHECKING:
    from ..regressors.base_parameters import BaseParameters

Kind = Literal["lagrangian", "euler_poincare"]
REQUIRED_FIELDS = ("DESCRIPTION", "q", "qd", "parameters", "lagrangian", "nominal")
NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*")
MAX_NAME = 40
# C89 ... C23 keywords (the ones not starting with an underscore) and common keyword macros.
C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if "
    "inline int long register restrict return short signed sizeof static struct switch typedef "
    "union unsigned void volatile while alignas alignof bool constexpr false nullptr "
    "static_assert thread_local true typeof typeof_unqual complex imaginary noreturn asm "
    "fortran".split()
)
# Identifiers the C library reserves for future use with external linkage (C99 7.26).
RESERVED = re.compile(r"(str|mem|wcs|is|to)[a-z].*|.*_t")
# Object-like macros of the standard headers and predefined by GCC/Clang in GNU modes: the runtime
# passes the name and its upper-case form through macro arguments (ELS_CAT(ELS_SYS, ...)), where
# such a macro would be expanded. Compared with the name and with its upper-case form.
MACROS = frozenset(
    "errno stdin stdout stderr math_errhandling linux unix i386 NULL EOF BUFSIZ FILENAME_MAX "
    "FOPEN_MAX TMP_MAX L_tmpnam SEEK_SET SEEK_CUR SEEK_END EXIT_SUCCESS EXIT_FAILURE RAND_MAX "
    "MB_CUR_MAX HUGE_VAL HUGE_VALF HUGE_VALL INFINITY NAN FP_NAN FP_INFINITE FP_ZERO "
    "FP_SUBNORMAL FP_NORMAL MATH_ERRNO MATH_ERREXCEPT CLOCKS_PER_SEC TIME_UTC CHAR_BIT "
    "EDOM ERANGE EILSEQ I".split()
)
# Macro prefixes reserved by headers the generated library includes (math.h: FP_, MATH_;
# time.h: TIME_ followed by an upper-case letter).
MACRO_PREFIXES = ("FP_", "MATH_", "TIME_")
MAX_LABEL = 64
_TEXT = re.compile(r"[^\x00-\x1f\x7f\\]*")


@dataclass(frozen=True)
class SystemSpec:
    """A validated system definition (only SymPy objects, no derived quantities).

    Attributes:
        name: system name, a C identifier (it prefixes every generated C symbol).
        description: one line.
        kind: "lagrangian" or "euler_poincare".
        q: n generalized coordinates.
        qd: n generalized velocities (body rates for euler_poincare).
        parameters: p unknown constant parameters.
        lagrangian: L(q, qd; p).
        nominal: a valid numeric value for every parameter (SI units).
        labels: {"q": [n display names], "qd": [n display names]}.
        units: {"q": [n units], "qd": [n units]}.
        lambda_form: the form of Lambda (:data:`derive.mechanics.gain_form.FORMS`).
        origin: the system module file it was loaded from (None: built in Python).
    """

    name: str
    description: str
    kind: Kind
    q: tuple[sp.Symbol, ...]
    qd: tuple[sp.Symbol, ...]
    parameters: tuple[sp.Symbol, ...]
    lagrangian: sp.Expr
    nominal: dict[sp.Symbol, sp.Rational]
    labels: dict[str, tuple[str, ...]] = dataclasses.field(default_factory=dict)
    units: dict[str, tuple[str, ...]] = dataclasses.field(default_factory=dict)
    lambda_form: str = gain_form.DEFAULT
    origin: Path | None = dataclasses.field(default=None, compare=False, repr=False)
    # Regrouping of physical parameters into ``parameters`` (derive/regressors/base_parameters.py),
    # if any.
    physical: BaseParameters | None = dataclasses.field(default=None, compare=False,
                                                          repr=False)
    urdf: str | None = dataclasses.field(default=None, compare=False, repr=False)  # URDF text

    @property
    def n(self) -> int:
        """Number of degrees of freedom."""
        return len(self.q)


def _symbols(name: str, field: str, value: object) -> tuple[sp.Symbol, ...]:
    if not isinstance(value, (tuple, list)) or not value:
        raise SystemDefinitionError(name, field, "must be a non-empty tuple of SymPy symbols")
    for item in value:
        if not isinstance(item, sp.Symbol):
            raise SystemDefinitionError(name, field, f"holds {item!r}, which is not a SymPy Symbol")
    if len(set(value)) != len(value):
        raise SystemDefinitionError(name, field, "repeats a symbol")
    return tuple(value)


def check_name(name: object) -> str:
    """Return ``name`` if it can name a system (C prefix, folder name).

    Raises:
        SystemNameError: saying which rule it breaks.
    """
    if not isinstance(name, str):
        raise SystemNameError(repr(name), "must be a string")
    if name.startswith("_"):
        raise SystemNameError(name, "begins with an underscore (reserved to the C implementation)")
    if not NAME.fullmatch(name):
        raise SystemNameError(
            name,
            "must be a C identifier [A-Za-z][A-Za-z0-9_]* (it prefixes every generated C "
            "symbol and names the output folder)",
        )
    if len(name) > MAX_NAME:
        raise SystemNameError(name, f"is longer than {MAX_NAME} characters")
    if "__" in name or name.endswith("_"):
        raise SystemNameError(
            name,
            "holds a double underscore or ends with one (C symbols <name>_... would hold '__', "
            "reserved to the implementation)",
        )
    if name in C_KEYWORDS:
        raise SystemNameError(name, "is a C keyword")
    if RESERVED.fullmatch(name):
        raise SystemNameError(
            name,
            "is reserved by the C standard library (str/mem/wcs/is/to + lower-case letter, or "
            "a _t suffix)",
        )
    upper = name.upper()
    if name in MACROS or upper in MACROS:
        macro = name if name in MACROS else upper
        raise SystemNameError(name, f"is (or upper-cases to) the standard or predefined C macro "
                              f"{macro}")
    if (upper + "_").startswith(MACRO_PREFIXES):
        raise SystemNameError(
            name,
            f"has the macro prefix {upper}_, reserved by the C library "
            f"({', '.join(MACRO_PREFIXES)} + upper-case letter)",
        )
    return name


def _texts(name: str, field: str, value: object, n: int, default: str) -> dict[str, tuple]:
    """Validate LABELS / UNITS: {"q": [n str], "qd": [n str]}, filling defaults."""
    if value is None:
        value = {}
    if not isinstance(value, dict) or set(value) - {"q", "qd"}:
        raise SystemDefinitionError(name, field, 'must be a dict with keys "q" and/or "qd"')
    out = {}
    for key in ("q", "qd"):
        items = value.get(key)
        if items is None:
            out[key] = tuple(default.format(key=key, k=k + 1) for k in range(n))
            continue
        if not isinstance(items, (list, tuple)) or len(items) != n:
            raise SystemDefinitionError(name, field, f'["{key}"] must be a list of {n} strings')
        for item in items:
            bad = (
                not isinstance(item, str)
                or len(item) > MAX_LABEL
                or not _TEXT.fullmatch(item)
                or "*/" in item
                or (field == "LABELS" and not item.strip())
            )
            if bad:
                raise SystemDefinitionError(
                    name,
                    field,
                    f'["{key}"] holds {item!r}: want a string of at most {MAX_LABEL} characters '
                    'without control characters, backslashes or "*/"'
                    + (", not blank" if field == "LABELS" else ""),
                )
        out[key] = tuple(items)
    return out


def spec_from_fields(name: str, **fields: object) -> SystemSpec:
    """Validate system fields given as keywords (DESCRIPTION, KIND, q, qd, parameters,
    lagrangian, nominal, LABELS, UNITS, LAMBDA_FORM) and return the :class:`SystemSpec`.

    Raises:
        SystemNameError, SystemDefinitionError.
    """
    return spec_from_module(name, SimpleNamespace(**fields))


KNOWN_FIELDS = (*REQUIRED_FIELDS, "KIND", "LABELS", "UNITS", "LAMBDA_FORM", "URDF",
                "physical_parameters", "physical_nominal")


def _misspelled(module: object, field: str) -> str:
    """`` (found 'nominals': misspelled?)`` when the module holds a name close to ``field``."""
    import difflib

    try:
        names = [k for k in vars(module) if not k.startswith("_") and k not in KNOWN_FIELDS]
    except TypeError:  # an object without __dict__
        return ""
    close = difflib.get_close_matches(field, names, n=1, cutoff=0.75)
    return f" (the module defines {close[0]!r}: misspelled?)" if close else ""


def _stray(stray: set, declared: tuple[sp.Symbol, ...]) -> str:
    """Why L's symbols outside q, qd and the parameters are there: a symbol re-created with
    other assumptions than the declared one of the same name is a different SymPy symbol."""
    same = {str(d): d for d in declared}
    twins = sorted((s for s in stray if str(s) in same), key=str)
    if twins:
        s = twins[0]
        def spelled(sym: sp.Symbol) -> str:
            given = [f"{k}=True" for k in ("positive", "real") if sym.assumptions0.get(k)]
            return ", ".join(given[:1]) or "no assumptions"

        return (f"uses a symbol {s} that is not the declared {s}: it was created again with "
                f"other assumptions ({spelled(s)} instead of {spelled(same[str(s)])}), and "
                "SymPy treats such symbols as different; create each symbol once and use that "
                "object everywhere")
    return "uses undeclared symbols: " + ", ".join(sorted(str(s) for s in stray))


def spec_from_module(name: str, module: ModuleType | SimpleNamespace | Any) -> SystemSpec:
    """Validate a system module and return its :class:`SystemSpec`.

    Raises:
        SystemNameError: the name cannot prefix C symbols or name a folder.
        SystemDefinitionError: naming the first missing or malformed field.
    """
    check_name(name)
    from ..regressors.base_parameters import from_module  # optional physical_parameters (issue 10)

    regrouped = from_module(name, module)
    if regrouped is not None:
        namespace, bp = regrouped
        return dataclasses.replace(spec_from_module(name, namespace), physical=bp)
    for field in REQUIRED_FIELDS:
        if not hasattr(module, field):
            raise SystemDefinitionError(name, field, "is missing" + _misspelled(module, field))
    kind = getattr(module, "KIND", "lagrangian")
    if kind not in ("lagrangian", "euler_poincare"):
        raise SystemDefinitionError(
            name, "KIND", f"is {kind!r}, not 'lagrangian' or 'euler_poincare'"
        )
    q = _symbols(name, "q", module.q)
    qd = _symbols(name, "qd", module.qd)
    params = _symbols(name, "parameters", module.parameters)
    if len(q) != len(qd):
        raise SystemDefinitionError(name, "qd", f"has {len(qd)} symbols but q has {len(q)}")
    if set(q) & set(qd) or (set(q) | set(qd)) & set(params):
        raise SystemDefinitionError(name, "parameters", "shares symbols with q or qd")
    if kind == "euler_poincare" and len(q) != 3:
        raise SystemDefinitionError(name, "q", "must have 3 entries for an euler_poincare system")
    lag = module.lagrangian
    if not isinstance(lag, sp.Expr):
        raise SystemDefinitionError(name, "lagrangian", "must be a SymPy expression")
    stray = lag.free_symbols - set(q) - set(qd) - set(params)
    if stray:
        raise SystemDefinitionError(name, "lagrangian", _stray(stray, (*q, *qd, *params)))
    if kind == "euler_poincare" and lag.free_symbols & set(q):
        raise SystemDefinitionError(
            name, "lagrangian", "of an euler_poincare system must not depend on q"
        )
    nominal = module.nominal
    if not isinstance(nominal, dict):
        raise SystemDefinitionError(name, "nominal", "must be a dict parameter -> number")
    missing = [str(p) for p in params if p not in nominal]
    if missing:
        raise SystemDefinitionError(name, "nominal", f"lacks a value for {', '.join(missing)}")
    values: dict[sp.Symbol, sp.Rational] = {}
    for p in params:
        v = sp.nsimplify(nominal[p], rational=True)
        if not v.is_real or not v.is_finite:
            raise SystemDefinitionError(
                name, "nominal", f"value of {p} is not a finite real number"
            )
        values[p] = v
    description = module.DESCRIPTION
    if not isinstance(description, str):
        raise SystemDefinitionError(name, "DESCRIPTION", "must be a string")
    labels = _texts(name, "LABELS", getattr(module, "LABELS", None), len(q), "{key}_{k}")
    units = _texts(name, "UNITS", getattr(module, "UNITS", None), len(q), "")
    form = getattr(module, "LAMBDA_FORM", gain_form.DEFAULT)
    if not isinstance(form, str) or form not in gain_form.FORMS:
        raise SystemDefinitionError(
            name, "LAMBDA_FORM", f"is {form!r}, not one of {', '.join(map(repr, gain_form.FORMS))}"
        )
    return SystemSpec(name, description, cast(Kind, kind), q, qd, params, lag, values, labels,
                      units, form, urdf=_urdf(name, getattr(module, "URDF", None)))


def _urdf(name: str, value: object) -> str | None:
    """The URDF field: text, or a function of no argument returning it (called here)."""
    if callable(value):
        try:
            value = value()
        except Exception as err:  # the user's code: any failure becomes a typed error
            why = f"raised {type(err).__name__}: {err}"
            raise SystemDefinitionError(name, "URDF", why) from None
    if value is not None and (not isinstance(value, str) or "<robot" not in value):
        raise SystemDefinitionError(name, "URDF", "must be the text of a URDF (<robot ...>) or a "
                                    "function of no argument returning it")
    return value
