"""Per-run inputs: seeds, sweep cells and dispersed scenario tables.

Run ``i`` of a campaign with master seed ``s`` gets the seed ``SeedSequence(s, spawn_key=(i,))``
(the i-th child of ``SeedSequence(s).spawn``), so runs 0..N-1 are the same whatever N. Each
dispersion ``k`` draws from its own generator ``default_rng([seed_i, k])``, in agent-id order, so
adding a dispersion does not change the draws of the others. Inputs are recorded as the values
that enter the scenario (column names ``in.<section>.<key>[axis]``,
``in.agents.<id>.<key>[axis]``, ``in.agents.<id>.params.<name>``, ``sweep.<section>.<key>``).
"""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np
from scipy.linalg import expm

from .errors import DispersionError
from .spec import Campaign, Dispersion, Distribution


def run_seed(master: int, run_id: int) -> int:
    """The 63-bit seed of run ``run_id`` (independent of the number of runs)."""
    ss = np.random.SeedSequence(master, spawn_key=(run_id,))
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))


def sweep_cell(camp: Campaign, run_id: int) -> list[tuple[str, Any]]:
    """Swept (key, value) pairs of a run: the grid of sweep values (mixed radix, first key
    fastest) visited cyclically by run id."""
    out, rest = [], run_id
    for key, vals in camp.sweep:
        out.append((key, vals[rest % len(vals)]))
        rest //= len(vals)
    return out


def set_key(raw: dict[str, Any], key: str, value: Any) -> None:
    """raw[section][field] = value (the section table is created when absent)."""
    sec, _, fld = key.partition(".")
    tab = raw.setdefault(sec, {})
    if not isinstance(tab, dict):
        raise DispersionError(str(raw.get("name", "?")), key, f"[{sec}] is not a table")
    tab[fld] = value


def draws(dist: Distribution, rng: np.random.Generator | None, size: int) -> list[Any]:
    """``size`` samples (Python scalars); ``rng`` None: the central value (dry runs)."""
    if rng is None:
        return [dist.central()] * size
    if dist.kind == "uniform":
        return rng.uniform(dist.arg("low"), dist.arg("high"), size).tolist()
    if dist.kind == "normal":
        return rng.normal(dist.arg("mean"), dist.arg("std"), size).tolist()
    if dist.kind == "loguniform":
        lo, hi = math.log(dist.arg("low")), math.log(dist.arg("high"))
        return np.exp(rng.uniform(lo, hi, size)).tolist()
    vals = dist.arg("values")
    idx = rng.choice(len(vals), size=size, p=dist.arg("weights"))
    return [vals[int(i)] for i in idx]


def _transform(mode: str, nominal: Any, v: Any) -> Any:
    if mode == "absolute":
        return v
    if mode == "offset":
        return nominal + v
    if mode == "relative":
        return nominal * (1.0 + v)
    return nominal * v


def _num(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _draws_for(d: Dispersion, rng, size: int, shared: list | None) -> list[Any]:
    """Draws for one agent (or the section key) with ``size`` entries, honoring ``per``."""
    if d.per == "run":
        assert shared is not None  # per-run draws are made once, by the caller
        return shared * size
    if d.per == "agent":
        return draws(d.dist, rng, 1) * size
    return draws(d.dist, rng, size)


def _entries(c: str, d: Dispersion, nominal: Any, n: int, col: str) -> tuple[str, Any]:
    """Classify a nominal value: ('scalar'|'vector'|'table'|'matrix', value)."""
    where = f"dispersions.{d.key}"
    if nominal is None:
        if d.mode != "absolute":
            raise DispersionError(c, where, f"mode {d.mode!r} needs a nominal value of "
                                  f"{col[3:]} in the base scenario")
        return ("vector", [0.0] * n) if d.per == "axis" else ("scalar", 0.0)
    if d.mode != "absolute":
        flat = nominal if isinstance(nominal, list) else (
            list(nominal.values()) if isinstance(nominal, dict) else [nominal])
        flat = [x for r in flat for x in (r if isinstance(r, list) else [r])]
        if not flat or not all(_num(x) for x in flat):
            raise DispersionError(c, where, f"mode {d.mode!r} needs a numeric nominal value of "
                                  f"{col[3:]}, got {nominal!r}")
    if isinstance(nominal, dict):
        return "table", nominal
    if isinstance(nominal, list) and nominal and all(isinstance(r, list) for r in nominal):
        if d.field != "inertia" or len(nominal) != n or any(len(r) != n for r in nominal):
            raise DispersionError(c, where, f"{col[3:]}: a matrix nominal must be an {n} x {n} "
                                  "inertia")
        return "matrix", nominal
    if isinstance(nominal, list):
        return "vector", nominal
    return ("vector", [nominal] * n) if d.per == "axis" else ("scalar", nominal)


def _spd(M: np.ndarray, moments: list[float], rng, rot: float) -> tuple[np.ndarray, np.ndarray]:
    """Rotate the principal frame of symmetric M by exp(W) (W skew, entries ~ N(0, rot^2)) and
    give it the principal moments ``moments``; returns (symmetric matrix, rotation vector)."""
    n = M.shape[0]
    _, V = np.linalg.eigh(M)
    W = np.zeros((n, n))
    if rot > 0 and rng is not None:
        A = rng.normal(0.0, rot, (n, n))
        W = np.triu(A, 1) - np.triu(A, 1).T
    R = expm(W) @ V
    J = R @ np.diag(moments) @ R.T
    return 0.5 * (J + J.T), W[np.triu_indices(n, 1)]


def _disperse(c: str, d: Dispersion, nominal: Any, rng, n: int, shared: list | None,
              col: str, inputs: dict[str, Any]) -> Any:
    kind, nom = _entries(c, d, nominal, n, col)
    if kind == "scalar":
        v = _transform(d.mode, nom, _draws_for(d, rng, 1, shared)[0])
        inputs[col] = v
        return v
    if kind == "table":
        vs = _draws_for(d, rng, len(nom), shared)
        out = {k: _transform(d.mode, x, v) for (k, x), v in zip(nom.items(), vs, strict=True)}
        inputs.update({f"{col}.{k}": v for k, v in out.items()})
        return out
    if kind == "matrix":
        M = np.array(nom, dtype=float)
        lam = np.linalg.eigvalsh(M)
        vs = _draws_for(d, rng, n, shared)
        mom = [float(_transform(d.mode, x, v)) for x, v in zip(lam.tolist(), vs, strict=True)]
        J, w = _spd(M, mom, rng, d.rotation)
        inputs.update({f"{col}.moment[{i}]": v for i, v in enumerate(mom)})
        inputs.update({f"{col}.rotation[{i}]": float(v) for i, v in enumerate(w)})
        return J.tolist()
    vs = _draws_for(d, rng, len(nom), shared)
    vec = [_transform(d.mode, x, v) for x, v in zip(nom, vs, strict=True)]
    inputs.update({f"{col}[{i}]": v for i, v in enumerate(vec)})
    return vec


def apply_one(d: Dispersion, raw: dict[str, Any], rng: np.random.Generator | None, n: int,
              inputs: dict[str, Any], c: str = "?") -> None:
    """Apply dispersion ``d`` to ``raw`` in place, recording the values in ``inputs``; ``c`` is
    the campaign name (for errors)."""
    shared = draws(d.dist, rng, 1) if d.per == "run" else None
    if d.section != "agents":
        tab = raw.setdefault(d.section, {})
        tab[d.field] = _disperse(c, d, tab.get(d.field), rng, n, shared,
                                 f"in.{d.key}", inputs)
        return
    agents = sorted((a for a in raw.get("agents", []) if isinstance(a, dict)),
                    key=lambda a: a.get("id", 0))
    for a in agents:
        if d.agents is None or a.get("id") in d.agents:
            a[d.field] = _disperse(c, d, a.get(d.field), rng, n, shared,
                                   f"in.agents.{a.get('id')}.{d.field}", inputs)


def group_sizes(camp: Campaign) -> list[int]:
    """Uniforms each dispersion draws per run (its group's columns in a Sobol design)."""
    from .design import Counter

    out = []
    for d in camp.dispersions:
        counter = Counter()
        apply_one(d, copy.deepcopy(camp.base_raw), counter, camp.n, {}, camp.name)  # type: ignore[arg-type]
        out.append(counter.used)
    return out


def realize(camp: Campaign, run_id: int) -> tuple[dict[str, Any], dict[str, Any], int]:
    """(scenario table, recorded inputs, seed) of run ``run_id``; deterministic."""
    seed = run_seed(camp.seed, run_id)
    raw = copy.deepcopy(camp.base_raw)
    inputs: dict[str, Any] = {}
    for key, v in sweep_cell(camp, run_id):
        set_key(raw, key, copy.deepcopy(v))
        inputs[f"sweep.{key}"] = v
    if camp.sobol_n is not None:
        from .design import UniformSource, row

        parts = row(camp.seed, run_id, camp.sobol_n, group_sizes(camp))
        for k, d in enumerate(camp.dispersions):
            apply_one(d, raw, UniformSource(parts[k]), camp.n, inputs, camp.name)  # type: ignore[arg-type]
        return raw, inputs, seed
    for k, d in enumerate(camp.dispersions):
        apply_one(d, raw, np.random.default_rng([seed, k]), camp.n, inputs, camp.name)
    return raw, inputs, seed
