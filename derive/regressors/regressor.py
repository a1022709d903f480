"""Linear-in-parameters factorization E(x; p) = Theta* phi(x) (the paper's regressor form).

Any matrix E (r x c) whose entries are finite sums theta_k(p) E_k(x) is written as
E = sum_k theta_k E_k = Theta* phi with one column of Theta* per (k, row) pair for which row of
E_k is non-zero: Theta*[row, j] = theta_k and phi[j, :] = E_k[row, :]. Theta* thus has exactly one
non-zero entry per column; its pattern is the structure mask of Remark 7. Parameter functions
multiplying the same E_k (up to a number) are merged, so theta are base-parameter combinations.
"""

from __future__ import annotations

import random
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass

import sympy as sp

from ..errors import NoFiniteFactorizationError
from ..exact import linear_form
from ..exact.algebra import Point, angles_of, expand


@dataclass(frozen=True)
class Regressor:
    """Theta* phi form of a matrix E (rows x cols).

    Attributes:
        name: "M", "C", "G", "M2M1", "M2M1C1" or "M2M1G1".
        exists: whether a finite form exists; when False only ``reason`` is set.
        theta: the P parameter functions theta_k(p).
        Theta: Theta*, rows x m (m regressor rows), one non-zero entry per column.
        phi: m x cols, depends on the state only.
        mask: rows x m, 1 where Theta* is structurally non-zero.
        reason: why no form exists (names the entry and the factor).
        decided: False when existence was not decided within the budget (then exists is False
            and ``reason`` says why; checks report it as undecided).
        terms: the number of terms of phi expanded, when phi is kept as sums of products
            (:mod:`derive.proofs.cross_form`); None: phi is expanded as it stands.
    """

    name: str
    exists: bool
    theta: tuple[sp.Expr, ...] = ()
    Theta: sp.ImmutableMatrix | None = None
    phi: sp.ImmutableMatrix | None = None
    mask: sp.ImmutableMatrix | None = None
    reason: str | None = None
    decided: bool = True
    terms: int | None = None

    def expanded_terms(self) -> int:
        """Terms of phi expanded (0 without a form)."""
        if self.phi is None:
            return 0
        if self.terms is not None:
            return self.terms
        return sum(len(sp.Add.make_args(e)) for e in self.phi if e != 0)

    @property
    def m(self) -> int:
        """Number of regressor rows (columns of Theta*)."""
        return 0 if self.phi is None else self.phi.rows


class _Mixed(Exception):
    def __init__(self, factor: sp.Expr) -> None:
        self.factor = factor


def _split_product(
    term: sp.Expr, params: set[sp.Symbol], seen: dict[sp.Expr, set] | None = None
) -> tuple[sp.Expr, sp.Expr]:
    """term = p_part * x_part with all numbers in x_part; raise _Mixed on a mixed factor.
    ``seen`` caches the free symbols of factors shared by many terms (a common denominator)."""
    p_part, x_part = sp.Integer(1), sp.Integer(1)
    for f in sp.Mul.make_args(term):
        if seen is None:
            used = f.free_symbols
        else:
            used = seen.get(f)
            if used is None:
                used = seen[f] = f.free_symbols
        if not used & params:
            x_part *= f
        elif used <= params:
            p_part *= f
        else:
            raise _Mixed(f)
    return p_part, x_part


def split_product(term: sp.Expr, params: set[sp.Symbol]) -> tuple[sp.Expr, sp.Expr] | None:
    """term = p_part * x_part (numbers in x_part), or None when a factor mixes parameters and
    state (public for :mod:`derive.regressors.base_parameters`)."""
    try:
        return _split_product(term, params)
    except _Mixed:
        return None


def _terms(e: sp.Expr, params: set[sp.Symbol]) -> list[tuple[sp.Expr, sp.Expr]]:
    """(theta, x) pairs with e = sum theta * x; try the expanded form, then the cancelled one."""
    seen: dict[sp.Expr, set] = {}
    try:
        return [_split_product(t, params, seen) for t in sp.Add.make_args(expand(e))]
    except _Mixed:
        pass
    num, den = sp.fraction(sp.cancel(sp.together(e)))
    den_p, den_x = sp.Integer(1), sp.Integer(1)
    coeff, factors = sp.factor_list(den)
    for base, power in factors:
        used = base.free_symbols
        if used <= params:
            den_p *= base**power
        elif used & params:
            raise _Mixed(base**power)
        else:
            den_x *= base**power
    pairs = []
    for t in sp.Add.make_args(sp.expand(num)):
        p_part, x_part = _split_product(t, params, seen)
        pairs.append((p_part / den_p, x_part / (coeff * den_x)))
    return pairs


def factorize(name: str, E: sp.MatrixBase, parameters: tuple[sp.Symbol, ...]) -> Regressor:
    """Write E = Theta* phi; raise :class:`NoFiniteFactorizationError` if impossible.

    Entries that the exact ring holds with every generator either a parameter or a state
    function, and denominators only in the state, are split there (:mod:`derive.exact.linear_form`);
    the others (parameter denominators, mixed factors, refusals) in SymPy. Both give the same
    Theta* and phi for polynomial entries; rational phi entries are written as an expanded
    numerator over the factored state denominator.

    Args:
        name: the matrix's name, used in errors and in the result.
        E: rows x cols matrix in parameters p and state symbols x.
        parameters: the symbols p that Theta* may depend on (all others are state).
    """
    fast = linear_form.groups(E, parameters)
    if fast is not None:
        return _assemble(name, E, fast)
    return _factorize_sympy(name, E, parameters)


def _factorize_sympy(
    name: str, E: sp.MatrixBase, parameters: tuple[sp.Symbol, ...]
) -> Regressor:
    """:func:`factorize` by SymPy expansion (any entries; the refusals name the factor)."""
    params = set(parameters)
    by_theta: dict[sp.Expr, dict[tuple[int, int], list[sp.Expr]]] = defaultdict(dict)
    for r in range(E.rows):
        for c in range(E.cols):
            e = sp.sympify(E[r, c])
            if e == 0:
                continue
            try:
                pairs = _terms(e, params)
            except _Mixed as mixed:
                raise NoFiniteFactorizationError(name, (r, c), mixed.factor) from None
            for theta, x in pairs:
                if theta.is_number:  # parameter-free part: a known term, not a regressor
                    raise NoFiniteFactorizationError(name, (r, c), theta * x)
                by_theta[theta].setdefault((r, c), []).append(x)
    # Merge parameter functions whose coefficient matrices agree up to a number.
    merged: dict[tuple, list] = {}
    for theta, lists in by_theta.items():
        sums = ((rc, expand(sp.Add(*xs))) for rc, xs in lists.items())  # one Add per entry
        entries = {rc: x for rc, x in sums if x != 0}
        if not entries:
            continue
        first = min(entries)
        scale = entries[first].as_coeff_Mul()[0]
        normal = tuple(sorted((rc, expand(x / scale)) for rc, x in entries.items()))
        key = normal  # structural equality (SymPy expressions hash and compare by tree)
        if key in merged:
            merged[key][0] += scale * theta
        else:
            merged[key] = [scale * theta, dict(normal)]
    groups = sorted(merged.values(), key=lambda g: sp.default_sort_key(g[0].as_coeff_Mul()[1]))
    for group in groups:
        scale, theta = sp.factor_terms(group[0]).as_coeff_Mul()
        group[0], group[1] = theta, {rc: expand(scale * x) for rc, x in group[1].items()}
    return _assemble(name, E, groups)


def _assemble(name: str, E: sp.MatrixBase, groups: list) -> Regressor:
    """The Regressor of ``groups`` [theta_k, {(row, col): E_k entry}] (theta_k clean, numbers in
    the entries), in their order."""
    theta_list: list[sp.Expr] = []
    columns: list[tuple[int, int]] = []  # (k, row)
    phi_rows: list[list[sp.Expr]] = []
    for k, (theta, entries) in enumerate(groups):
        theta_list.append(theta)
        for r in sorted({rc[0] for rc in entries}):
            columns.append((k, r))
            phi_rows.append([entries.get((r, c), sp.Integer(0)) for c in range(E.cols)])
    m = len(columns)
    Theta = sp.zeros(E.rows, m)
    mask = sp.zeros(E.rows, m)
    for j, (k, r) in enumerate(columns):
        Theta[r, j] = theta_list[k]
        mask[r, j] = 1
    phi = sp.Matrix(phi_rows) if m else sp.zeros(0, E.cols)
    return Regressor(
        name,
        True,
        tuple(theta_list),
        sp.ImmutableMatrix(Theta),
        sp.ImmutableMatrix(phi),
        sp.ImmutableMatrix(mask),
    )


def try_factorize(name: str, E: sp.MatrixBase, parameters: tuple[sp.Symbol, ...]) -> Regressor:
    """Like :func:`factorize`, but return ``exists=False`` with the reason instead of raising."""
    try:
        return factorize(name, E, parameters)
    except NoFiniteFactorizationError as err:
        return Regressor(name, False, reason=str(err))



# --- Existence of a finite form for E = N / d, decided at exact rational points -------------------
#
# A finite form sum theta_k(p) E_k(x) has a denominator a(p) b(x) (pure factors only). Two exact
# certificates refute it without expanding E (sin/cos enter through rational points on the unit
# circle, the image of the Weierstrass t-form, where polynomials factor uniquely):
# - separability: 1/d has a finite form only if d(x, p) = a(p) b(x), i.e.
#   d(x, p) d(x0, p0) == d(x0, p) d(x, p0); one exact point where the two sides differ proves that
#   1/d, hence M^-1 and (through det(M_j M_i^-1) = det M_j / det M_i) M_j M_i^-1, has no form.
# - poles: for one entry N/d with one parameter v kept symbolic and every other symbol at a
#   rational point x0, the v-poles of a finite form are roots of the pure-p part of d, which
#   divides d at any other state x1; a reduced v-denominator of N/d at x0 that does not divide
#   d(x1, v) proves that the entry has no form.


def _mixed_point(
    state: Point, params: Point, pset: set[sp.Symbol], keep: frozenset[sp.Symbol] = frozenset()
) -> Point:
    """A point with the state values (and angles) of ``state``, the values of the parameters
    ``pset`` from ``params``, and the symbols ``keep`` left symbolic."""
    out = Point((), (), random.Random(0))
    out.circle = dict(state.circle)
    out.values = {s: v for s, v in state.values.items() if s not in pset}
    out.values.update({s: v for s, v in params.values.items() if s in pset})
    for s in keep:
        out.values.pop(s, None)
    return out


def not_separable(d: sp.Expr, params: tuple[sp.Symbol, ...], tries: int = 3) -> str | None:
    """An exact certificate (as text) that d(x, p) is not a(p) b(x), or None if none was found."""
    rng = random.Random(3)
    syms, angles, pset = d.free_symbols, angles_of(d), set(params)
    for _ in range(tries):
        X, X0 = Point(syms, angles, rng), Point(syms, angles, rng)
        v: dict[tuple[int, int], sp.Expr] = {}
        for a in (0, 1):
            for b in (0, 1):
                v[a, b] = _mixed_point((X, X0)[a], (X, X0)[b], pset).evaluate(d)
        lhs, rhs = v[0, 0] * v[1, 1], v[1, 0] * v[0, 1]
        if v[1, 1] != 0 and lhs.is_Rational and rhs.is_Rational and lhs != rhs:
            return (
                f"det = {d} does not separate into parameter and state factors "
                f"(d(x,p) d(x0,p0) = {lhs} != d(x0,p) d(x,p0) = {rhs} at exact rational points)"
            )
    return None


def pole_certificate(
    N: sp.Expr, d: sp.Expr, params: tuple[sp.Symbol, ...], tries: int = 2
) -> str | None:
    """An exact certificate (as text) that N/d has no finite form, or None if none was found."""
    syms = N.free_symbols | d.free_symbols
    angles = angles_of(N) | angles_of(d)
    return _pole_search(syms, angles, lambda at: at.evaluate(N), d, params, tries)[0]


def product_pole_certificate(
    factors: list[sp.MatrixBase], d: sp.Expr, params: tuple[sp.Symbol, ...], tries: int = 2
) -> tuple[str | None, bool]:
    """:func:`pole_certificate` for N = the 1 x 1 product of ``factors`` (e.g. a row of M_j, the
    adjugate of M_i and a column of C_i), evaluated factor by factor (the large symbolic
    product is never formed), and whether N was seen non-zero at a point (False: N may be 0).
    The symbols and angles are those of the factors (the same as N's unless a symbol cancels)."""
    syms = set(d.free_symbols).union(*(f.free_symbols for f in factors))
    angles = angles_of(d).union(*(angles_of(f) for f in factors))

    def value(at: Point) -> sp.Expr:
        out = sp.Matrix(at.evaluate(factors[0]))
        for f in factors[1:]:
            out = out * sp.Matrix(at.evaluate(f))
        return out[0, 0]

    return _pole_search(syms, angles, value, d, params, tries)


def _pole_search(
    syms: set[sp.Symbol],
    angles: set[sp.Symbol],
    value: Callable[[Point], sp.Expr],
    d: sp.Expr,
    params: tuple[sp.Symbol, ...],
    tries: int,
) -> tuple[str | None, bool]:
    rng = random.Random(11)
    nonzero = False
    for v in [p for p in params if p in d.free_symbols]:
        for _ in range(tries):
            X0, X1 = Point(syms, angles, rng), Point(syms, angles, rng)
            keep = frozenset({v})
            at0 = _mixed_point(X0, X0, set(params), keep)
            at1 = _mixed_point(X1, X0, set(params), keep)
            d0, d1, n0 = at0.evaluate(d), at1.evaluate(d), value(at0)
            if n0 is not sp.nan and sp.expand(n0) != 0:
                nonzero = True
            if d0 == 0 or d1 == 0 or not (d0.free_symbols <= {v} and n0.free_symbols <= {v}):
                continue
            den = sp.Poly(d0, v).exquo(sp.Poly(d0, v).gcd(sp.Poly(n0, v)))
            if den.degree() > 0 and not sp.Poly(d1, v).rem(den).is_zero:
                return (
                    f"its {v}-poles at one state (roots of {den.as_expr()}) are not roots of det "
                    "at another state: the denominator mixes parameters and state (exact points)"
                ), True
    return None, nonzero
