"""The derivation's outputs: ``derivation.json`` (machine-read contract) and ``derivation.md``.

JSON keys: system, kind, q, qd, parameters (srepr lists), lagrangian (srepr, null for
Euler-Poincare systems; the reduced Lagrangian is under reduced_lagrangian), M, C, G (srepr),
regressors (name -> exists, decided, theta, Theta, phi, phi_terms, mask, reason; decided false:
existence not settled within the budget; phi null with phi_terms set: a form of more than
MAX_REPORT_TERMS terms expanded, not written), checks (name -> holds, residual, why, witness,
budget, parts, required, note; budget: null, or {max_work, reached} in term products when an
undecided check was stopped by its deterministic work budget, or {seconds, per_check, total} when
it was stopped by its time budget, :mod:`derive.budget`), structures, lambda_form (the
form of the K_tau gain Lambda, :mod:`derive.mechanics.gain_form`) and base_parameters (null, or for
a system written in physical parameters the regrouping of
:meth:`derive.regressors.base_parameters.BaseParameters.document`: physical and base names, each
base parameter as text, LaTeX and polynomial terms, the physical nominal values and the base
nominal values they map to).

Estimate structures (:mod:`derive.regressors.structure`): ``checks[name]`` is the result under the
default structure ("full"), so ``checks[name]["holds"]`` keeps its meaning. Each structure-dependent
check (``derive.derivation.STRUCTURE_CHECKS``) also carries ``checks[name]["structures"]``:
structure name -> {holds, residual, why, witness, budget, parts} (the "full" entry repeats the top
level). The top-level ``structures`` object gives ``default``, ``names`` (in order), per structure
the ``masks`` (block key -> n x m 0/1 rows, leader and follower blocks, for the regressors that
exist) and ``failed`` (the required checks that do not hold under it; code generation refuses a
structure whose list is not empty unless overridden). The output is deterministic: no times, no
paths.
"""

from __future__ import annotations

import json
from typing import Any

import sympy as sp

from . import checks as checks_registry
from .derivation import REQUIRED, STRUCTURE_CHECKS, Derivation
from .exact.algebra import Decision
from .mechanics import gain_form
from .proofs import closedloop as cl
from .regressors import structure as st
from .regressors.base_parameters import identifiability

MAX_TEXT = 4000  # residual strings longer than this are summarised
MAX_LATEX = 3000


# phi of more terms than this (expanded) is not written into the reports: SymPy's srepr and
# latex order every sum (spacecraft_mrp's cross-agent phi, about 320 000 terms as sums of
# products: 30 MB and about 40 s); its size is given instead (``phi_terms``).
MAX_REPORT_TERMS = 20_000


def _srepr(e: Any) -> str | None:
    return None if e is None else sp.srepr(e)


def _phi_shown(r: Any) -> bool:
    return r.phi is not None and r.expanded_terms() <= MAX_REPORT_TERMS


def _residual_text(d: Decision) -> str:
    if d.holds is True:
        return "0"
    if d.residual is None:
        return d.why
    text = str(d.residual)
    if len(text) > MAX_TEXT:
        ops = sp.count_ops(d.residual)
        text = f"non-zero expression of {ops} operations (not shown)"
    if d.witness is not None:
        text += f"; exact value {d.witness} at a random rational point"
    return text


def _decision_json(d: Decision) -> dict[str, Any]:
    return {
        "holds": d.holds,
        "residual": _residual_text(d),
        "why": d.why,
        "witness": None if d.witness is None else str(d.witness),
        "budget": None if d.budget is None else dict(d.budget),
    }


def _check_json(c: Any) -> dict[str, Any]:
    entry = _decision_json(c.decision)
    entry["parts"] = {k: _decision_json(v) for k, v in c.parts.items()}
    return entry


def _masks(der: Derivation, structure: str) -> dict[str, dict[str, list[list[int]]]]:
    """role -> block key -> 0/1 rows, for the blocks whose regressor exists."""
    n = der.spec.n
    out: dict[str, dict[str, list[list[int]]]] = {}
    fregs = der.follower_regressors()
    for role, blocks, regs in (
        ("leader", cl.LEADER_BLOCKS, der.regressors),
        ("follower", cl.FOLLOWER_BLOCKS, fregs),
    ):
        out[role] = {
            key: [[int(v) for v in row] for row in st.mask(structure, regs[name], n).tolist()]
            for key, name in blocks
            if regs[name].exists and regs[name].phi is not None
        }
    return out


def _structures_json(der: Derivation) -> dict[str, Any]:
    names = list(der.structures) or [st.DEFAULT]
    return {
        "default": st.DEFAULT,
        "names": names,
        "description": {s: st.DESCRIPTIONS[s] for s in names},
        "failed": {s: der.failed(structure=s) for s in names},
        "masks": {s: _masks(der, s) for s in names},
    }


def to_json(der: Derivation) -> dict[str, Any]:
    """The JSON document (a dict) of a derivation."""
    spec, dyn = der.spec, der.dynamics
    regs = {}
    for name, r in der.regressors.items():
        regs[name] = {
            "exists": r.exists,
            "decided": r.decided,
            "theta": None if r.phi is None else [sp.srepr(t) for t in r.theta],
            "Theta": _srepr(r.Theta) if r.phi is not None else None,
            "phi": _srepr(r.phi) if _phi_shown(r) else None,
            "phi_terms": r.expanded_terms() if r.phi is not None else None,
            "mask": None if r.mask is None else [[int(v) for v in row] for row in r.mask.tolist()],
            "reason": r.reason,
        }
    checks = {}
    fixes = checks_registry.fixes(der)
    for name, c in der.checks.items():
        entry = _check_json(c)
        entry["required"] = name in REQUIRED
        entry["note"] = c.note
        if name in fixes:
            entry["fix"] = fixes[name]
        if name in STRUCTURE_CHECKS and der.structures:
            entry["structures"] = {s: _check_json(der.structures[s][name]) for s in der.structures}
        checks[name] = entry
    euler = spec.kind == "euler_poincare"
    return {
        "system": spec.name,
        "description": spec.description,
        "kind": spec.kind,
        "q": [sp.srepr(s) for s in spec.q],
        "qd": [sp.srepr(s) for s in spec.qd],
        "parameters": [sp.srepr(s) for s in spec.parameters],
        "nominal": {str(p): str(v) for p, v in spec.nominal.items()},
        "lagrangian": None if euler else sp.srepr(spec.lagrangian),
        "reduced_lagrangian": sp.srepr(spec.lagrangian) if euler else None,
        "M": sp.srepr(dyn.M),
        "C": sp.srepr(dyn.C),
        "G": sp.srepr(dyn.G),
        "regressors": regs,
        "checks": checks,
        "structures": _structures_json(der),
        "lambda_form": spec.lambda_form,
        "base_parameters": None if spec.physical is None else spec.physical.document(),
        "identifiability": identifiability(spec.lagrangian, tuple(spec.parameters)).document(),
    }


def json_text(der: Derivation) -> str:
    """Deterministic JSON text (sorted keys, trailing newline)."""
    return json.dumps(to_json(der), indent=2, sort_keys=True) + "\n"


def _tex(e: Any) -> str:
    if e is None:
        return "_not available_"
    text = sp.latex(e)
    if len(text) > MAX_LATEX:
        return f"_too large to display ({len(text)} characters of LaTeX; see derivation.json)_"
    return f"$$\n{text}\n$$"


def _status(h: bool | None) -> str:
    return {True: "holds", False: "fails", None: "undecided"}[h]


def _structures_md(der: Derivation) -> list[str]:
    """The structure-dependent checks side by side, one column per estimate structure."""
    names = list(der.structures)
    if not names:
        return []
    out = [
        "## Estimate structures",
        "",
        "The Lyapunov checks are proved per estimate structure; the table above shows the "
        f"default structure `{st.DEFAULT}`.",
        "",
    ]
    out += [f"- `{s}`: {st.DESCRIPTIONS[s]}" for s in names]
    out += ["", "| check | " + " | ".join(f"`{s}`" for s in names) + " |"]
    out.append("|---|" + "---|" * len(names))
    for name in STRUCTURE_CHECKS:
        cells = []
        for s in names:
            c = der.structures[s][name]
            bad = [k for k, d in c.parts.items() if d.holds is not True]
            cells.append(_status(c.holds) + (f" ({', '.join(bad)})" if bad else ""))
        out.append(f"| `{name}` | " + " | ".join(cells) + " |")
    out.append("")
    for s in names:
        failed = der.failed(structure=s)
        verdict = (
            "code generation allowed"
            if not failed
            else "required checks that do not hold: " + ", ".join(f"`{n}`" for n in failed)
        )
        out.append(f"- `{s}`: {verdict}.")
    out.append("")
    return out


def _base_parameters_md(der: Derivation) -> list[str]:
    """The "Base parameters" section: each theta_k as an expression of the physical parameters
    (LaTeX and plain text) with the nominal values; empty for a system given in base form."""
    bp = der.spec.physical
    if bp is None:
        return []
    doc = bp.document()
    phys = ", ".join(f"${sp.latex(p)}$" for p in bp.physical)
    out = [
        "## Base parameters",
        "",
        f"The Lagrangian is written in {len(bp.physical)} physical parameters ({phys}) and "
        f"regrouped into {len(bp.base)} base parameters that enter it linearly "
        "(`derive/regressors/base_parameters.py`; no smaller linear regrouping exists over its "
        "state monomials). Scenarios may give an agent's parameters in either form.",
        "",
        "| base | expression | plain text | nominal |",
        "|---|---|---|---|",
    ]
    for b in bp.base:
        k = str(b)
        out.append(f"| ${sp.latex(b)}$ | ${doc['latex'][k]}$ | `{doc['expressions'][k]}` | "
                   f"{doc['base_nominal'].get(k, '')} |")
    if doc["physical_nominal"]:
        out += ["", "Physical nominal values: " + ", ".join(
            f"{k} = {v}" for k, v in doc["physical_nominal"].items()) + "."]
    return [*out, ""]


def markdown(der: Derivation, banner: str) -> str:
    """The derivation report, LaTeX in $$ blocks (renders on common code-hosting sites)."""
    spec, dyn = der.spec, der.dynamics
    out = [banner, "", f"# Derivation report: `{spec.name}`", "", spec.description, ""]
    out += [
        f"- kind: `{spec.kind}`",
        f"- n = {spec.n}",
        "- q: " + ", ".join(f"${sp.latex(s)}$" for s in spec.q),
        "- qd: " + ", ".join(f"${sp.latex(s)}$" for s in spec.qd),
        "- parameters: " + ", ".join(f"${sp.latex(s)}$" for s in spec.parameters),
        f"- K_tau gain: `{spec.lambda_form}`, {gain_form.DESCRIPTIONS[spec.lambda_form]} "
        "(the theorems are proved, and the library admits gains, for this form)",
        "",
        *_base_parameters_md(der),
    ]
    failed = der.failed()
    verdict = (
        "every required check holds: code generation is allowed"
        if not failed
        else f"required checks that do not hold: {', '.join(f'`{n}`' for n in failed)}"
    )
    out += [
        "## Checks at a glance",
        "",
        f"Verdict: {verdict}.",
        "",
        "| check | result | required for code generation | note |",
        "|---|---|---|---|",
    ]
    for name, c in der.checks.items():
        note = (c.note or c.decision.why).replace("|", "/")
        out.append(
            f"| `{name}` | {_status(c.holds)} | {'yes' if name in REQUIRED else 'no'} | {note} |"
        )
    fixes = checks_registry.fixes(der)
    if fixes:
        out += ["", "Known fixes of the failed required checks:", ""]
        out += [f"- `{name}`: {text}" for name, text in fixes.items()]
    idf = identifiability(spec.lagrangian, tuple(spec.parameters))
    out += ["", f"Identifiability: L has rank {idf.rank} in its {len(idf.parameters)} "
            "parameters (over independent state functions, sin^2 + cos^2 = 1 used)."]
    if idf.hidden:
        out += ["Not identifiable: these parameter directions leave L unchanged, so no "
                "experiment can tell them apart (regroup them: give `physical_parameters`, or "
                "drop one parameter per direction):", ""]
        out += ["- " + ", ".join(f"d{p} = {v}" for p, v in h.items()) for h in idf.hidden]
    out += ["", *_structures_md(der), "## Lagrangian", "", _tex(spec.lagrangian), ""]
    for name in ("M", "C", "G"):
        out += [f"## {name}", "", _tex(getattr(dyn, name)), ""]
    out += [
        "## Regressors",
        "",
        "Each matrix E is written E = Θ* φ; Θ* has one parameter function per column "
        "(its pattern is the structure mask of Remark 7). Cross-agent terms use agent i "
        "(leader) and j (follower) symbols.",
        "",
    ]
    for name, r in der.regressors.items():
        out += [f"### {name}", ""]
        if not r.exists or r.phi is None:
            out += [f"{'No finite form' if not r.exists else 'Exists'}: {r.reason}", ""]
            continue
        out += [
            f"θ = ({', '.join(f'${sp.latex(t)}$' for t in r.theta) or 'none'}), "
            f"{r.m} regressor rows.",
            "",
            "Θ* =",
            "",
            _tex(r.Theta),
            "",
            "φ =",
            "",
            _tex(r.phi) if _phi_shown(r) else (
                f"_too large to display ({r.expanded_terms()} terms expanded; not written "
                f"into the reports above {MAX_REPORT_TERMS}; the C kernels compute it)_"),
            "",
        ]
    out += ["## Checks in detail", ""]
    for name, c in der.checks.items():
        out += [f"### `{name}`: {_status(c.holds)}", ""]
        if c.decision.why:
            out += [c.decision.why, ""]
        if c.holds is not True:
            out += ["Residual:", "", _tex(c.decision.residual), ""]
            if c.decision.witness is not None:
                out += [
                    f"Exact value at a random rational point: ${sp.latex(c.decision.witness)}$",
                    "",
                ]
        for part, d in c.parts.items():
            out.append(
                f"- part `{part}`: {_status(d.holds)}"
                + (
                    f" (value {d.witness} at a random rational point)"
                    if d.witness is not None
                    else ""
                )
            )
        if c.parts:
            out.append("")
        for sname, per in der.structures.items():
            if sname == st.DEFAULT or name not in per:
                continue
            sc = per[name]
            out += [f"Under structure `{sname}`: {_status(sc.holds)}.", ""]
            if sc.holds is not True:
                if sc.decision.why:
                    out += [sc.decision.why, ""]
                for part, pd in sc.parts.items():
                    out.append(f"- part `{part}`: {_status(pd.holds)}")
                out.append("")
    return "\n".join(out).rstrip() + "\n"
