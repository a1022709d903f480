"""Render the per-system C library (wrapper .h/.c, Makefile, example) from ``templates/``.

The templates hold layout only; this module supplies the facts: sizes, estimate blocks, and for
every wrapper-to-kernel call the C expression bound to each kernel input and output (in the
kernel's argument order, so a change of a Function's signature re-wires the wrapper).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import jinja2

from .. import precision
from ..regressors.structure import DESCRIPTIONS as STRUCTURE_DESCRIPTIONS
from ..resources import TEMPLATES
from . import toolchain
from .emit import C99, fast_math_refusal
from .laws import BOUND, Block, Laws
from .layout import DEFAULT_STRUCTURE, GAINS, LIMITS, STRUCTURES, Quantity, gain_doc, masks
from .ranges import range_checks
from .stability import NEWTON_STEPS, STATE

LOCALS = ("o.", "d.", "next.", "&o.", "&d.", "&h")
# Checked as a whole before any kernel call (check_gains/check_limits, leader/follower_finite).
CHECKED = ("est->", "g->", "&g->", "lim->", "&lim->", "mask->")

# Kernel input name -> C expression, per wrapper context.
# Gains and limits: the kernel input is the struct member of the same name (layout.GAINS/LIMITS).
_GAINS = {**{q.name: ("&g->" if q.size == 1 else "g->") + q.name for q in GAINS},
          **{q.name: ("&lim->" if q.size == 1 else "lim->") + q.name for q in LIMITS},
          "dt": "&dt", "w2": "&w2", "dtau2": "&dtau2", "m_k": "&m_k", "eps": "&eps"}
_LEADER_IN = {"q": "x->q", "qd": "x->qd", "r": "r", "qm": "est->qm", "qdm": "est->qdm",
              "K_tau": "est->K_tau", **_GAINS}
_FOLLOWER_IN = {"q": "xj->q", "qd": "xj->qd", "q_i": "xi->q", "qd_i": "xi->qd",
                "tau_i": "tau_i", "K_tau": "est->K_tau", **_GAINS}
_OUT = {"tau": "o.tau", "tau_ad": "o.tau_ad", "tau_c": "o.tau_c", "dtau_ad": "o.dtau_ad",
        "inject": "o.inject", "dt_max": "&o.dt_max"}


@dataclass(frozen=True)
class Call:
    """One kernel invocation: inputs/outputs as C expressions, inputs to check for finiteness."""

    entry: str
    kernel: str
    args: list[str]
    res: list[str]
    finite: list[tuple[str, str]]

    @property
    def res_ptr(self) -> list[str]:
        """Outputs through pointer parameters ``o``, ``d``, ``w2``, ``dtau2`` (the kernel
        writes straight into the caller's buffers)."""
        out = []
        for r in self.res:
            if r.startswith(("o.", "d.")):
                r = r[0] + "->" + r[2:]
            elif r.startswith(("&o.", "&d.")):
                r = "&" + r[1] + "->" + r[3:]
            elif r in ("&w2", "&dtau2"):
                r = r[1:]
            out.append(r)
        return out

    @property
    def res_direct(self) -> list[str]:
        """Outputs written straight into the caller's ``out`` / ``rates`` (unchecked path)."""
        return [f"out->{r[2:]}" if r.startswith("o.") else
                f"rates->{r[2:]}" if r.startswith("d.") else r for r in self.res]


def _length(laws: Laws, expr: str, nnz: int) -> str:
    """Array length as the header's macro where one applies."""
    S = laws.system.upper()
    if expr in ("p", "p_i", "p_j"):
        return f"{S}_NP"
    if nnz == laws.n and not expr.startswith("&"):
        return f"{S}_NQ"
    return str(nnz)


def _call(laws: Laws, entry: str, ins: dict[str, str], outs: dict[str, str]) -> Call:
    f: ca.Function = laws.functions[entry]
    args, finite = [], []
    for i, name in enumerate(f.name_in()):
        expr = ins[name] if name in ins else f"est->{name}"
        args.append(expr)
        if not expr.startswith(LOCALS + CHECKED):
            finite.append((expr, _length(laws, expr, f.nnz_in(i))))
    res = []
    for name in f.name_out():
        if name in outs:
            res.append(outs[name])
        elif name.endswith("_next"):
            res.append(f"next.{name[:-5]}")
        elif name.startswith("d"):
            res.append(f"d.{name[1:]}")
        else:
            raise KeyError(f"{f.name()}: output {name} has no binding")
    return Call(entry, f.name(), args, res, finite)


def _ideal(blocks: list[Block]) -> dict[str, str]:
    out = {f"Theta_{b.key}": f"e.Theta_{b.key}" for b in blocks if b.size}
    return {**out, "K_tau": "e.K_tau"}


def _masks(blocks: list[Block]) -> dict[str, str]:
    return {f"mask_{b.key}": f"mask->Theta_{b.key}" for b in blocks if b.size}


def calls(laws: Laws) -> dict[str, Call]:
    """Every kernel call of the wrapper, keyed by the template's name for it (no "follower" and
    "ideal_follower" for a leaders-only library)."""
    energy = {"w2": "&w2", "dtau2": "&dtau2"}
    out = {
        "leader": _call(laws, "leader_control_rates", {**_LEADER_IN, **_masks(laws.leader_blocks)},
                        {**_OUT, **energy}),
        "bound_start": _call(laws, "bound_start", _GAINS, {"bound": "b"}),
        "bound_newton": _call(laws, "bound_newton", {"bound": "b"},
                              {"state": "next", "done": f"&next[{len(STATE) - 1}]"}),
        "bound_finish": _call(laws, "bound_finish", {"bound": "b"}, {"dt_max": "h"}),
        "plant": _call(laws, "plant", {"q": "x->q", "qd": "x->qd", "tau": "tau", "p": "p"},
                       {"dq": "d.q", "dqd": "d.qd", "piv": "piv"}),
        "mass_matrix": _call(laws, "mass_matrix", {"p": "p", "q": "q"},
                             {"M": "m", "piv": "piv"}),
        "ideal_leader": _call(laws, "ideal_leader", {"p": "p", "q": "q"},
                              {**_ideal(laws.leader_blocks), "piv": "piv"}),
    }
    if not laws.has_follower:  # leaders-only library
        return out
    out["follower"] = _call(laws, "follower_control_rates",
                            {**_FOLLOWER_IN, **_masks(laws.follower_blocks)}, {**_OUT, **energy})
    out["ideal_follower"] = _call(laws, "ideal_follower",
                                  {"p_j": "p_j", "p_i": "p_i", "q": "q_j", "q_i": "q_i"},
                                  {**_ideal(laws.follower_blocks), "piv_i": "piv_i",
                                   "piv_j": "piv_j"})
    return out


def _block(b: Block) -> dict:
    rows = "; ".join(" ".join(str(x) for x in row) for row in b.mask)
    text = f"[{rows}]" if b.cols else "[]"
    return {"key": b.key, "regressor": b.regressor, "rows": b.rows, "cols": b.cols,
            "size": b.size, "mask_text": text, "patterns": masks(b)}


def context(laws: Laws, der_info: dict, banner: str, override: list[str],
            builds: tuple[str, ...] = precision.BUILDS) -> dict:
    """Template context (all layout facts; no math); ``builds``: the precisions shipped."""
    blocks: dict[str, dict] = {}
    for b in laws.follower_blocks + laws.leader_blocks:
        blocks.setdefault(b.key, _block(b))
    return {
        "system": laws.system,
        "S": laws.system.upper(),
        "banner": banner,
        "override": override,
        "n": laws.n,
        "n_params": laws.n_params,
        "blocks": list(blocks.values()),
        "leader_blocks": [_block(b) for b in laws.leader_blocks],
        "follower_blocks": [_block(b) for b in laws.follower_blocks],
        "kernels": [{"entry": k, "name": f.name()} for k, f in laws.functions.items()],
        "calls": calls(laws),
        "c99": C99,
        "newton_steps": NEWTON_STEPS,
        "bound_len": len(BOUND) + 1,
        "bound_state": BOUND.index(STATE[0]),
        "bound_done": BOUND.index(STATE[-1]),
        "state_len": len(STATE),
        "structures": STRUCTURES,  # in code order: a structure's code is its index
        "structure_descriptions": STRUCTURE_DESCRIPTIONS,
        "default_structure": DEFAULT_STRUCTURE,
        "fast_math_refusal": fast_math_refusal(laws.system),
        "strict_flags": " ".join(toolchain.STRICT),
        "opt_flags": " ".join(toolchain.OPT),
        "unsafe_math_flags": " ".join(toolchain.UNSAFE_MATH),
        "lambda_scalar": laws.lambda_form == "scalar",
        # The builds the Makefile makes, in order (derive.precision).
        "builds": [{"name": b, "kernels": precision.stem(f"{laws.system}_kernels", b),
                    "wrapper": precision.stem(laws.system, b),
                    "example": precision.stem("example", b),
                    "flags": " ".join(precision.defines(laws.system, b))} for b in builds],
        # The gains and limits structs, member by member (name, C array size or None, doc).
        "gain_members": [(q.name, None if q.size == 1 else "NQ",
                          gain_doc(q.name, q.doc, laws.lambda_form)) for q in GAINS],
        "limit_members": [(q.name, None if q.size == 1 else "NQ", q.doc) for q in LIMITS],
        "gain_checks": _struct_checks(GAINS, "g", laws.system.upper()),
        "limit_checks": _struct_checks(LIMITS, "lim", laws.system.upper()),
        # Leaders-only library: the follower types and entry points are not emitted.
        "has_follower": laws.has_follower,
        "follower_absent": None if laws.follower_absent is None else
        laws.follower_absent.document(),
        **der_info,
    }


def _struct_checks(members: tuple[Quantity, ...], ptr: str, S: str) -> dict[str, list[str]]:
    def access(name: str, indexed: bool) -> str:
        return f"{ptr}->{name}" + ("[i]" if indexed else "")
    return range_checks(((q, q.size != 1) for q in members), access, S)


def environment() -> jinja2.Environment:
    """Jinja2 environment over templates/ (StrictUndefined, no autoescape, trimmed blocks)."""
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(TEMPLATES)),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        autoescape=False,
    )


def render(name: str, ctx: dict) -> str:
    """Render ``templates/<name>.jinja``."""
    return environment().get_template(f"{name}.jinja").render(**ctx)
