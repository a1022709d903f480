"""The derivation's outputs: ``derivation.json`` (machine-read contract) and ``derivation.md``.

JSON keys: system, kind, q, qd, parameters (srepr lists), lagrangian (srepr, null for
Euler-Poincare systems; the reduced Lagrangian is under reduced_lagrangian), M, C, G (srepr),
regressors (name -> exists, theta, Theta, phi, mask, reason) and checks (name -> holds, residual,
why, witness, parts, required). The output is deterministic: no times, no paths.
"""

from __future__ import annotations

import json
from typing import Any

import sympy as sp

from .algebra import Decision
from .derivation import REQUIRED, Derivation

MAX_TEXT = 4000  # residual strings longer than this are summarised
MAX_LATEX = 3000


def _srepr(e: Any) -> str | None:
    return None if e is None else sp.srepr(e)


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
    }


def to_json(der: Derivation) -> dict[str, Any]:
    """The JSON document (a dict) of a derivation."""
    spec, dyn = der.spec, der.dynamics
    regs = {}
    for name, r in der.regressors.items():
        regs[name] = {
            "exists": r.exists,
            "theta": None if r.phi is None else [sp.srepr(t) for t in r.theta],
            "Theta": _srepr(r.Theta) if r.phi is not None else None,
            "phi": _srepr(r.phi),
            "mask": None if r.mask is None else [[int(v) for v in row] for row in r.mask.tolist()],
            "reason": r.reason,
        }
    checks = {}
    for name, c in der.checks.items():
        entry = _decision_json(c.decision)
        entry["required"] = name in REQUIRED
        entry["note"] = c.note
        entry["parts"] = {k: _decision_json(v) for k, v in c.parts.items()}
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
        "",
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
    out += ["", "## Lagrangian", "", _tex(spec.lagrangian), ""]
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
            _tex(r.phi),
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
    return "\n".join(out).rstrip() + "\n"
