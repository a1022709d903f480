"""One campaign run: realize its scenario, simulate, compute metrics and verdicts (a table row).

Everything that can go wrong inside a run (an invalid dispersed scenario, a SimulationError, a
non-finite state, any other exception) becomes the row's ``status`` and ``error``; it never
escapes. Row columns: run_id, seed, status, error, wall_s, traj_xxh64, in.* / sweep.* (inputs),
m.* (metrics.json flattened, plus the aggregates below), pass.<criterion>, pass.
"""

from __future__ import annotations

import json
import math
import time
from typing import Any

import numpy as np

from .. import native
from .. import scenario as scn
from ..errors import RuntimeElsyncError, ScenarioError, SimulationError
from ..metrics import all_errors, metrics, scan
from ..simulate import Result, simulate
from .dispersion import realize
from .spec import AGGREGATES as spec_aggregates
from .spec import Campaign, scenario

STATUSES = ("ok", "invalid", "simulation_error", "nonfinite", "error")
AGGREGATES = spec_aggregates  # m.<name>: the network-wide figures of aggregates()


def trajectory_hash(res: Result) -> str:
    """Bit-for-bit identity of a run: 16 hex digits, the XXH64 (seed 0) of the 32 bytes formed by
    the XXH64 digests (8 bytes little-endian each) of the sampled times, states, signals and
    peaks (float64, C order), in that order. Hashed in C (``runtime/csrc/scan.c``) at memory
    speed; not a cryptographic hash (identity, not authentication)."""
    lib = native.load(res.scenario.system.name, res.scenario.system.folder)
    parts = [native.xxh64(lib, np.asarray(a, np.float64)) for a in (res.t, res.sig, res.peaks)]
    parts.insert(1, scan(res)[0])    # y's digest, from the one pass over the states
    return f"{native.xxh64(lib, np.array(parts, dtype='<u8')):016x}"


def flatten(d: dict[str, Any], prefix: str) -> dict[str, Any]:
    """Nested metrics dict -> {'m.agent.1.max_abs_tau_c': ...} (leaves only)."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(flatten(v, f"{prefix}{k}."))
        elif isinstance(v, (list, tuple)):
            out[f"{prefix}{k}"] = json.dumps(v)
        else:
            out[f"{prefix}{k}"] = v
    return out


def aggregates(res: Result, m: dict, window: float,
               errs: list[tuple[np.ndarray, np.ndarray]] | None = None) -> dict[str, float]:
    """Network-wide figures: peak max|tau_c| / min tau_max (every accepted step; exact for a
    uniform tau_max, conservative otherwise), max saturated fraction, max final sync error, max
    RMS sync error over the last ``window`` s, last sample time with |tau_c| > tau_max (-1: none).
    ``errs``: runtime.metrics.all_errors of ``res`` when the caller has them already.
    """
    errs = all_errors(res) if errs is None else errs
    sc = res.scenario
    ag = m["agents"].values()
    last = res.t >= res.t[-1] - window
    rms = 0.0
    for sync, _ in errs:
        rms = max(rms, float(np.sqrt(np.mean(sync[last] ** 2))))
    # Last sample where any agent's |tau_c| exceeds tau_max (the latest over agents): the
    # tau_c blocks of every agent at once, a (K, N, n) view of the signals (Result.signal).
    n, N = res.layout.n, len(res.layout.ids)
    tau_c = res.sig[:, 2 * n:2 * n + 4 * n * N].reshape(len(res.t), N, 4, n)[:, :, 1, :]
    over = np.flatnonzero((np.abs(tau_c) > sc.tau_max).any(axis=(1, 2)))
    t_sat = float(res.t[over[-1]]) if len(over) else -1.0
    return {
        "m.peak_tau_c_ratio": max(a["max_abs_tau_c"] for a in ag) / float(sc.tau_max.min()),
        "m.max_saturated_fraction": max(a["saturated_fraction"] for a in ag),
        "m.max_final_error": max(a["final_error"] for a in ag),
        "m.max_rms_error": rms if math.isfinite(rms) else math.inf,
        "m.last_saturated_t": t_sat,
    }


def verdicts(camp: Campaign, row: dict[str, Any]) -> dict[str, bool]:
    """pass.<criterion> for the active criteria and the overall ``pass`` (False unless ok)."""
    cr, ok = camp.criteria, row["status"] == "ok"
    out: dict[str, bool] = {}
    if cr.tau_c_ratio is not None:
        out["pass.tau_c_ratio"] = ok and row["m.peak_tau_c_ratio"] <= cr.tau_c_ratio
    if cr.rms_sync_error is not None:
        out["pass.rms_sync_error"] = ok and row["m.max_rms_error"] <= cr.rms_sync_error
    if cr.no_saturation_after is not None:
        out["pass.no_saturation_after"] = ok and row["m.last_saturated_t"] < cr.no_saturation_after
    if cr.estimates_bounded:
        out["pass.estimates_bounded"] = ok and bool(row.get("m.estimates_bounded", False))
    out["pass"] = ok and all(out.values())
    return out


def _jsonable(v: Any) -> Any:
    return json.dumps(v) if isinstance(v, (list, dict)) else v


def scenario_of(camp: Campaign, run_id: int) -> tuple[scn.Scenario, dict[str, Any], int]:
    """The validated scenario of a run (raises the scenario's typed error when invalid)."""
    raw, inputs, seed = realize(camp, run_id)
    return scenario(f"{camp.name}-{run_id}", raw, camp.base_dir), inputs, seed


def run(camp: Campaign, run_id: int,
        realized: tuple[dict[str, Any], dict[str, Any], int] | None = None
        ) -> tuple[dict[str, Any], Result | None]:
    """Evaluate run ``run_id``: (row, result or None when it failed). ``realized``: its
    (scenario table, inputs, seed) when they do not come from the run id (rare-event chains)."""
    t0 = time.perf_counter()
    raw, inputs, seed = realized if realized is not None else realize(camp, run_id)
    row: dict[str, Any] = {"run_id": run_id, "seed": seed, "status": "ok", "error": ""}
    row.update({k: _jsonable(v) for k, v in inputs.items()})
    res = None
    try:
        sc = scenario(f"{camp.name}-{run_id}", raw, camp.base_dir)
        res = simulate(sc)
        errs = all_errors(res)
        m = metrics(res, errs)
        row["traj_xxh64"] = trajectory_hash(res)
        row.update(flatten(m, "m."))
        row.update(aggregates(res, m, camp.criteria.window, errs))
    except ScenarioError as exc:
        row.update(status="invalid", error=str(exc))
    except SimulationError as exc:
        row.update(status="nonfinite" if "non-finite" in str(exc) else "simulation_error",
                   error=str(exc))
    except (RuntimeElsyncError, ArithmeticError, ValueError, TypeError, KeyError,
            IndexError, np.linalg.LinAlgError) as exc:
        row.update(status="error", error=f"{type(exc).__name__}: {exc}")
    if row["status"] == "ok" and not all(math.isfinite(v) for k, v in row.items()
                                         if k.startswith("m.") and isinstance(v, float)):
        row.update(status="nonfinite", error="a metric is not finite")
    if row["status"] != "ok":
        res = None
    row.update(verdicts(camp, row))
    row["wall_s"] = time.perf_counter() - t0
    return row, res


def run_batch(camp: Campaign, run_ids: list[int]) -> list[dict[str, Any]]:
    """Rows of several runs (one Dask task)."""
    return [run(camp, i)[0] for i in run_ids]
