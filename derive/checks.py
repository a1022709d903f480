"""The registry of named checks: one entry per check, the one home of what a check is.

Each :class:`CheckSpec` declares the check's name (the ``derivation.json`` key), whether code
generation requires it, whether it runs per estimate structure (:mod:`derive.regressors.structure`),
the note shown beside it, the one-line fix printed under a failed required check when a known one
exists, and how it is computed. The derivation runs the registry in order; the report, the
command line's table and the pipeline's refusal read it; the tests read it too.

Adding a check: one entry here (its ``compute`` reads the :class:`Context`), plus its test. A
check computed together with others (the Lyapunov theorems: one computation per structure
decides a theorem and its injection variant) names its ``group``; :mod:`derive.derivation` runs
the group.

>>> [c.name for c in REGISTRY if c.per_structure]
['theorem_1', 'theorem_1_with_injection', 'theorem_2', 'theorem_2_with_sibling_injection']
>>> spec("theorem_2").required, spec("proposition_2_paper_D2").required
(True, False)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .derivation import Derivation


class Context:
    """What a check's ``compute`` reads: the dynamics, the three agents (own symbols, leader
    ``_i``, follower ``_j``), and, built on first use by ``load``, the regressors and the
    cross-agent checks' deciders."""

    def __init__(self, dyn: Any, own: Any, leader: Any, follower: Any,
                 load: Callable[[], tuple[dict[str, Any], dict[str, Callable[[], Any]]]]) -> None:
        self.dyn, self.own, self.leader, self.follower = dyn, own, leader, follower
        self._load = load
        self._loaded: tuple[dict[str, Any], dict[str, Callable[[], Any]]] | None = None

    def _get(self) -> tuple[dict[str, Any], dict[str, Callable[[], Any]]]:
        if self._loaded is None:
            self._loaded = self._load()
        return self._loaded

    @property
    def regs(self) -> dict[str, Any]:
        """Regressor name -> Regressor (M, C, G and the cross-agent ones)."""
        return self._get()[0]

    @property
    def cross_checks(self) -> dict[str, Callable[[], Any]]:
        """Cross-agent regressor name -> its decider."""
        return self._get()[1]


@dataclass(frozen=True)
class CheckSpec:
    """One named check (module docstring).

    Attributes:
        fix: given the derivation, the one-line fix of a failure when a known one applies
            (None: no known fix; the override ``--allow-failed-checks`` is always offered).
        compute: Context -> Decision (or a theorem result); None for a ``group`` member.
    """

    name: str
    required: bool
    doc: str
    per_structure: bool = False
    note: str = ""
    group: str | None = None
    fix: Callable[[Derivation], str | None] | None = None
    compute: Callable[[Context], Any] | None = None

    @property
    def needs_regressors(self) -> bool:
        """Whether ``compute`` reads the regressors (built, once, before the first such)."""
        return self.name.startswith("regressor_") or self.name.startswith("proposition")


def _lambda_fix(der: Derivation) -> str | None:
    """Theorem 2 with a diagonal non-scalar Lambda and a constant non-diagonal inertia: the
    weight M_i^-1 Lambda^-1 of K~_tau is not symmetric; Lambda = lambda I makes it so."""
    M = der.dynamics.M
    diagonal = all(M[r, c] == 0 for r in range(M.rows) for c in range(M.cols) if r != c)
    if der.spec.lambda_form == "diagonal" and der.dynamics.M_constant and not diagonal:
        return ('declare LAMBDA_FORM = "scalar" in the system module (Lambda = lambda I): with '
                "a non-diagonal constant inertia Theorem 2 holds for it (docs/derivation.md, "
                "finding 8)")
    return None


def _masked_fix(der: Derivation) -> str | None:
    """A theorem that holds with the full structure but not the masked one."""
    failing = [n for n in ("theorem_1", "theorem_2")
               if der.structures and der.structures.get("full", {}).get(n) is not None
               and der.structures["full"][n].holds is True
               and der.structures.get("masked", {}).get(n) is not None
               and der.structures["masked"][n].holds is not True]
    if failing:
        return (f"{', '.join(failing)} hold with the full structure only: scenarios should use "
                '[estimates] structure = "full" (the default)')
    return None


def _cross_fix(der: Derivation) -> str | None:
    missing = [k for k in ("M2M1", "M2M1C1", "M2M1G1")
               if k in der.regressors and not der.regressors[k].exists
               and der.regressors[k].decided]
    if missing and all(der.regressors[k].exists for k in ("M", "C", "G")):
        return ("no follower law exists (no finite cross-agent regressor); "
                "--allow-failed-checks generates a leaders-only library")
    return None


def _props(name: str) -> Callable[[Context], Any]:
    from .mechanics import properties

    return lambda c: getattr(properties, name)(c.dyn)


def _regressor(k: str) -> Callable[[Context], Any]:
    def run(c: Context) -> Any:
        from .derivation import regressor_check

        return regressor_check(c.regs[k], getattr(c.dyn, k))
    return run


def _cross(k: str) -> Callable[[Context], Any]:
    return lambda c: c.cross_checks[k]()


def _matching(name: str, *agents: str) -> Callable[[Context], Any]:
    def run(c: Context) -> Any:
        from .proofs import matching

        return getattr(matching, name)(*(getattr(c, a) for a in agents))
    return run


REGISTRY: tuple[CheckSpec, ...] = (
    CheckSpec("M_symmetric", True, "M(q) = M(q)^T", compute=_props("M_symmetric")),
    CheckSpec("M_positive_definite", False, "M(q) positive definite (at the nominal parameters "
              "and symbolically where decidable)", compute=_props("M_positive_definite")),
    CheckSpec("skew_Mdot_minus_2C", True, "Mdot - 2C skew-symmetric (the Christoffel C)",
              compute=_props("skew_Mdot_minus_2C")),
    CheckSpec("regressor_M", True, "M = Theta_M* phi_M exactly", compute=_regressor("M")),
    CheckSpec("regressor_C", True, "C = Theta_C* phi_C exactly", compute=_regressor("C")),
    CheckSpec("regressor_G", True, "G = Theta_G* phi_G exactly", compute=_regressor("G")),
    CheckSpec("regressor_M2M1", True, "M_j M_i^-1 = Theta* phi exactly",
              fix=_cross_fix, compute=_cross("M2M1")),
    CheckSpec("regressor_M2M1C1", True, "M_j M_i^-1 C_i = Theta* phi exactly",
              fix=_cross_fix, compute=_cross("M2M1C1")),
    CheckSpec("regressor_M2M1G1", True, "M_j M_i^-1 G_i = Theta* phi exactly",
              fix=_cross_fix, compute=_cross("M2M1G1")),
    CheckSpec("proposition_1", True, "matching conditions leader -> reference (corrected)",
              compute=_matching("proposition_1", "own")),
    CheckSpec("proposition_2", True, "matching conditions follower -> leader (corrected)",
              compute=_matching("proposition_2", "leader", "follower")),
    CheckSpec("proposition_2_paper_D2", False, "the paper's D_2* = G_2 as printed",
              note="the paper's D_2* = G_2; holds only when G = 0",
              compute=_matching("proposition_2_paper_D2", "leader", "follower")),
    CheckSpec("theorem_1", True, "Vdot + e^T Q e = 0 along the leader's closed loop",
              per_structure=True, group="theorem_1", fix=_masked_fix),
    CheckSpec("theorem_1_with_injection", False, "Theorem 1 with the follower deficiencies "
              "injected (eq. 8)", per_structure=True, group="theorem_1",
              note="follower deficiencies fed into the leader's plant, eq. (8)"),
    CheckSpec("theorem_2", True, "Vdot + e^T Q e = 0 along the follower's closed loop",
              per_structure=True, group="theorem_2",
              fix=lambda d: _lambda_fix(d) or _masked_fix(d)),
    CheckSpec("theorem_2_with_sibling_injection", False, "Theorem 2 when the leader has further "
              "followers", per_structure=True, group="theorem_2",
              note="the leader has further followers whose deficiencies enter its plant"),
)

NAMES: tuple[str, ...] = tuple(c.name for c in REGISTRY)
REQUIRED: tuple[str, ...] = tuple(c.name for c in REGISTRY if c.required)
STRUCTURE_CHECKS: tuple[str, ...] = tuple(c.name for c in REGISTRY if c.per_structure)
NOTES: dict[str, str] = {c.name: c.note for c in REGISTRY if c.note}
_BY_NAME = {c.name: c for c in REGISTRY}


def spec(name: str) -> CheckSpec:
    """The registry entry of ``name`` (KeyError for an unknown check)."""
    return _BY_NAME[name]


def fixes(der: Derivation) -> dict[str, str]:
    """Failed required check -> its one-line known fix (only those that have one)."""
    out = {}
    for name in der.failed():
        f = _BY_NAME[name].fix
        text = f(der) if f is not None else None
        if text:
            out[name] = text
    return out
