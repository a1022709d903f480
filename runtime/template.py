"""``elsync scenario new SYSTEM``: a scenario a user can start from, written from the generated
library's ``layout.json`` and ``derivation.json`` (the parameters, their nominal values, the
coordinates and whether followers exist) and the scenario schema (``scenario.SECTIONS``): every
section with every key it accepts, the required ones set, the others commented out. The text is
checked by loading it before it is written."""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

from .errors import ScenarioError
from .scenario import SECTIONS, from_dict
from .system import SystemInfo

# Defaults of the keys a template sets (the paper's gains; a user edits them).
SET: dict[str, dict[str, object]] = {
       "gains": {"k_p": 50.0, "k_v": 10.0, "Q": 10.0, "S": 10.0, "Lambda": 1.0},
       "limits": {"tau_max": 1.0, "delta": 0.1, "mu": 1.0},
       "reference": {"amplitude": 0.5, "omega": 0.33, "r_mode": "paper"},
       "estimates": {"init": "zero"}, "integrator": {"method": "dopri5", "rtol": 1e-6,
                                                     "atol": 1e-9},
       "output": {"t_final": 60.0, "dt": 0.01}, "metrics": {"window": 10.0}}


def _toml(v: object) -> str:
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml(x)}" for k, x in v.items()) + "}"
    return str(v)


def text(sysi: SystemInfo, leaders: int = 2, followers: int = 2) -> str:
    """The scenario text for ``sysi``: ``leaders`` leaders under node 0, each of the first
    ``followers`` leaders with one follower (none for a leaders-only library)."""
    if leaders < 1 or followers < 0 or followers > leaders:
        raise ValueError("need leaders >= 1 and 0 <= followers <= leaders")
    if sysi.leaders_only:
        followers = 0
    der = json.loads((sysi.folder / "derivation.json").read_text())
    nominal = {k: float(Fraction(v)) for k, v in der.get("nominal", {}).items()}
    params = {p: nominal.get(p, 1.0) for p in sysi.params}
    lines = [f"# A scenario of {sysi.name}, written by `elsync scenario new {sysi.name}`: edit the",
             "# gains, limits, reference and agents; every key each section accepts is listed",
             "# (the commented ones take their defaults). docs/runtime.md documents them.",
             f'description = "{sysi.name}: {leaders} leaders, {followers} followers"',
             f'system = "{sysi.name}"']
    edges = [[0, i] for i in range(1, leaders + 1)]
    edges += [[i, leaders + i] for i in range(1, followers + 1)]
    lines += [f"edges = {_toml(edges)}", "inject = true", ""]
    unproved = sysi.unproved_checks(sysi.default_structure)
    for sec, keys in SECTIONS.items():
        lines.append(f"[{sec}]")
        for key in sorted(keys):
            if key in SET.get(sec, {}):
                lines.append(f"{key} = {_toml(SET[sec][key])}")
            elif sec == "estimates" and key == "allow_unproved" and unproved:
                lines.append(f"allow_unproved = true  # {', '.join(unproved)} fail for this "
                             "system's default structure (derivation.md): run it anyway")
            else:
                lines.append(f"# {key} = ...")
        lines.append("")
    q = ", ".join(f"{n} (q{i + 1})" for i, n in enumerate(sysi.q))
    lines.append(f"# Agents: params in the library's order ({', '.join(sysi.params)}; nominal "
                 f"values from derivation.json); q0, qd0 per coordinate: {q}.")
    for aid in range(1, leaders + followers + 1):
        lines += ["[[agents]]", f"id = {aid}", f"params = {_toml(params)}",
                  f"q0 = {_toml([0.1 * (1 + (aid % 3))] * sysi.n)}",
                  f"qd0 = {_toml([0.0] * sysi.n)}", ""]
    return "\n".join(lines)


def write(sysi: SystemInfo, out: Path, leaders: int = 2, followers: int = 2,
          force: bool = False) -> Path:
    """Write the template to ``out`` (never over a file unless ``force``), after loading it."""
    import tomllib

    body = text(sysi, leaders, followers)
    from_dict(tomllib.loads(body), out.stem if out.stem.replace("-", "_").isidentifier()
              else "scenario", sysi.folder)
    if out.exists() and not force:
        raise ScenarioError(out.stem, str(out), "exists: choose another --out or pass --force")
    tmp = out.with_name(f".{out.name}.tmp")
    tmp.write_text(body + "\n")
    tmp.replace(out)
    return out
