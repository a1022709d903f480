"""``layout.json``: the estimate layout, gain/limit order and kernel names, as data next to the C.

The one channel from code generation to the runtime besides the C library itself (contract
``elsync.layout/1``): the runtime reads member order, sizes, offsets and structure masks from
here instead of parsing ``<system>.h``. Offsets and sizes count reals inside the C struct
(``<sys>_leader_t`` / ``<sys>_follower_t`` are exactly these members in this order, no padding).
Masks are column-major (entry (row, col) of an n x m block at index row + n col), one list per
structure: "full" (every entry adapted, the paper's theorems) and "masked" (Remark 7: only the
entries that are structurally non-zero in Theta*). ``physical_parameters`` is null, or for a
system written in physical parameters the regrouping's
:meth:`derive.regressors.base_parameters.BaseParameters.document` (the runtime maps an agent's
physical values to base values with its ``terms``). The ``lambda`` gain carries ``form``:
``"diagonal"`` (n independent entries) or ``"scalar"`` (the entries must be equal: the proofs hold
only for Lambda = lambda I), :mod:`derive.mechanics.gain_form`; the runtime refuses other gains for
the system. ``unproved`` maps a structure to the required checks that do not hold under it (e.g. the
masked structure of a non-diagonal inertia, where Theorems 1 and 2 fail); the runtime refuses such a
structure unless the scenario opts in (``[estimates] allow_unproved = true``). ``precisions``
lists the builds the library ships (``double``, ``float``; :mod:`derive.precision`).

A leaders-only library (:func:`derive.codegen.laws.follower_absent`: a cross-agent regressor has
no finite linear-in-parameters form, so the follower law cannot exist) has ``"follower": null``,
``"follower_absent": {"regressors": [...], "reason": "..."}`` and ``kernels.ideal_follower``
null; the runtime then refuses any follower edge (a node whose predecessor is not node 0).
"""

from __future__ import annotations

import json
from typing import NamedTuple

from ..mechanics.model import SystemSpec
from ..precision import BUILDS
from ..regressors.structure import DEFAULT as DEFAULT_STRUCTURE
from ..regressors.structure import STRUCTURES, pattern
from .laws import Block, Laws

SCHEMA = "elsync.layout/1"
class Quantity(NamedTuple):
    """A gain or limit: its one name (TOML key, layout.json, C member, kernel input), its size
    (1, or None for n), what it is, and the range the proofs need: value > lower (``strict``)
    or >= lower, and, when ``upper`` names another member, value < that member (entrywise). The
    wrapper's checks, layout.json and every flight-software parameter table come from here."""

    name: str
    size: int | None
    doc: str
    lower: float
    strict: bool = True
    upper: str | None = None


# The gains and limits, in the order of the C structs and of the runtime's gain row (the paper's
# symbols: K_p = k_p I, K_v = k_v I, Q = Q I, S = S I, Lambda = diag(Lambda)).
GAINS = (
    Quantity("k_p", 1, "K_p = k_p I, 1/s^2, > 0", 0.0),
    Quantity("k_v", 1, "K_v = k_v I, 1/s, > 0", 0.0),
    Quantity("Q", 1, "Lyapunov weight: Q = Q I, > 0", 0.0),
    Quantity("S", 1, "adaptation gain: S = S I, > 0", 0.0),
    Quantity("Lambda", None, "gain of K_tau: Lambda = diag(Lambda), each > 0", 0.0),
)
LIMITS = (
    Quantity("tau_max", None, "actuator bound per axis, N m, > 0", 0.0),
    Quantity("delta", None, "virtual-bound margin, 0 < delta < tau_max, N m", 0.0, True,
             "tau_max"),
    Quantity("mu", 1, "mu-modification weight, >= 0", 0.0, False),
    Quantity("m_min", 1, "lower bound of eig(M) over the parameter set, kg m^2, > 0", 0.0),
)
SCALAR_LAMBDA_DOC = ("gain of K_tau: Lambda = Lambda_1 I, every entry equal and > 0 (the theorems "
                     "of this system hold only for a scalar Lambda; see derivation.md)")


def bounds(q: Quantity) -> dict:
    """layout.json's range of ``q``: lower, lower_strict, upper (a member name or None)."""
    return {"lower": q.lower, "lower_strict": q.strict, "upper": q.upper}


def gain_doc(name: str, doc: str, lambda_form: str) -> str:
    """The doc of gain ``name`` for a system whose Lambda has ``lambda_form``."""
    return SCALAR_LAMBDA_DOC if name == "Lambda" and lambda_form == "scalar" else doc


def masks(b: Block) -> dict[str, list[int]]:
    """Column-major 0/1 list of ``b`` per structure name
    (:func:`derive.regressors.structure.pattern`)."""
    structural = [list(row) for row in b.mask] if b.cols else [[] for _ in range(b.rows)]
    return {s: pattern(s, structural) if b.cols else [] for s in STRUCTURES}


def _members(blocks: list[Block], n: int, tail: tuple[str, ...]) -> tuple[list[dict], int]:
    out, off = [], 0
    for b in blocks:
        if not b.size:
            continue
        out.append({"name": f"Theta_{b.key}", "regressor": b.regressor, "rows": b.rows,
                    "cols": b.cols, "offset": off, "size": b.size, "mask": masks(b)})
        off += b.size
    out.append({"name": "K_tau", "rows": n, "cols": n, "offset": off, "size": n * n})
    off += n * n
    for name in tail:
        out.append({"name": name, "offset": off, "size": n})
        off += n
    return out, off


def _names(spec: SystemSpec, attr: str, default: str) -> dict[str, list[str]]:
    """labels/units of q and qd from the spec when it has them, else the defaults."""
    given = getattr(spec, attr, None) or {}
    out = {}
    for key in ("q", "qd"):
        vals = list(given.get(key, ())) if isinstance(given, dict) else []
        out[key] = [str(v) for v in vals] if len(vals) == spec.n else \
            [default.format(key=key, k=k + 1) for k in range(spec.n)]
    return out


def layout(laws: Laws, spec: SystemSpec, banner: str = "",
           unproved: dict[str, list[str]] | None = None,
           builds: tuple[str, ...] = BUILDS) -> dict:
    """The layout document of ``laws`` (see module docstring and the team contract); ``banner``
    (JSON has no comments) goes into the extra key "banner"; ``unproved``: structure -> the
    required checks that do not hold under it (only structures with such checks); ``builds``:
    the precisions the library ships (:mod:`derive.precision`)."""
    n = laws.n
    leader, lsize = _members(laws.leader_blocks, n, ("qm", "qdm"))
    follower = None
    if laws.has_follower:
        members, fsize = _members(laws.follower_blocks, n, ())
        follower = {"members": members, "size": fsize}
    phys = None if spec.physical is None else spec.physical.document()
    s = laws.system
    return {
        "schema": SCHEMA,
        "system": s,
        "n": n,
        "parameters": [p.name for p in spec.parameters],
        "physical_parameters": phys,
        "q": [x.name for x in spec.q],
        "qd": [x.name for x in spec.qd],
        "labels": _names(spec, "labels", "{key}_{k}"),
        "units": _names(spec, "units", ""),
        "precisions": list(builds),
        "default_structure": DEFAULT_STRUCTURE,
        "structures": list(STRUCTURES),
        "unproved": {k: list(v) for k, v in (unproved or {}).items()},
        "leader": {"members": leader, "size": lsize},
        "follower": follower,
        **({} if laws.follower_absent is None else
           {"follower_absent": laws.follower_absent.document()}),
        "gains": [{"name": q.name, "size": q.size or n,
                   "doc": gain_doc(q.name, q.doc, laws.lambda_form), **bounds(q),
                   **({"form": laws.lambda_form} if q.name == "Lambda" else {})}
                  for q in GAINS],
        "limits": [{"name": q.name, "size": q.size or n, "doc": q.doc, **bounds(q)}
                   for q in LIMITS],
        "kernels": {"mass_matrix": f"{s}_mass_matrix", "ideal_leader": f"{s}_ideal_leader",
                    "ideal_follower": f"{s}_ideal_follower" if laws.has_follower else None},
        "banner": banner,
    }


def text(laws: Laws, spec: SystemSpec, banner: str = "",
         unproved: dict[str, list[str]] | None = None,
         builds: tuple[str, ...] = BUILDS) -> str:
    """``layout.json`` content (sorted keys would scramble the member order: kept as built)."""
    return json.dumps(layout(laws, spec, banner, unproved, builds), indent=2) + "\n"
