"""The runtime's Python API: ``simulate(scenario)`` returns trajectories and metrics as an
``xarray.Dataset`` (labelled arrays; nothing is written to disk).

Example (executed by tests/test_simulate_api.py):

>>> from elsync.runtime import simulate
>>> ds = simulate("paper_mu1", overrides={"output": {"t_final": 2.0}})
>>> ds.q.dims, ds.sizes["agent"], ds.sizes["axis"]
(('time', 'agent', 'axis'), 6, 3)
>>> ds.axis.values.tolist()
['phi', 'theta', 'psi']
>>> bool(abs(ds.tau).max() <= 1.0)    # applied torques stay within tau_max = 1 N m
True
>>> ds.attrs["structure"] in ("full", "masked"), ds.attrs["system"]
(True, 'spacecraft')
>>> float(ds.max_abs_tau_c.sel(agent=2)) > 1.0    # leader 2's command exceeds the limit
True
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import xarray as xr

from . import metrics as _metrics
from .scenario import Scenario, from_dict, load
from .simulate import Result
from .simulate import simulate as _run

SIGNALS = ("tau_ad", "tau_c", "tau", "u")
AGENT_METRICS = ("max_abs_tau_c", "max_abs_tau", "max_abs_plant_input", "saturated_fraction",
                 "final_error", "rms_error_last_10s", "rms_error_window",
                 "final_error_to_reference")


def simulate(scenario: str | Path | dict[str, Any] | Scenario, *,
             overrides: dict[str, Any] | None = None, generated: Path | None = None,
             name: str = "scenario", checked: bool = False) -> xr.Dataset:
    """Run a scenario and return an ``xarray.Dataset``.

    Args:
        scenario: a shipped scenario name, a ``.toml`` path, a parsed table (``dict``, named
            ``name``) or a validated :class:`runtime.scenario.Scenario`.
        overrides: per-section updates (``{"output": {"t_final": 5.0}}``), name/path only.
        generated: the generated system folder (else the scenario's ``system``).
        checked: every evaluation through the checked C API (same bits; slower).

    Returns:
        Dataset with coordinates ``time`` (K, s), ``agent`` (N ids), ``axis`` (n coordinate
        names); variables ``q``, ``qd``, ``tau_ad``, ``tau_c``, ``tau``, ``u``
        (time, agent, axis), ``q_ref``, ``qd_ref``, ``q_d``, ``r`` (time, axis),
        ``error_sync``, ``error_ref`` (time, agent), per-agent metrics (agent) and
        ``role``/``predecessor``; the run-level metrics and units in ``attrs``.
    Raises:
        runtime.errors.RuntimeElsyncError (typed) on any bad input.
    """
    if isinstance(scenario, Scenario):
        sc = scenario
    elif isinstance(scenario, dict):
        sc = from_dict(scenario, scenario.get("name", name), generated=generated)
    else:
        sc = load(str(scenario), overrides, generated=generated)
    return to_dataset(_run(sc, checked=checked))


def to_dataset(res: Result) -> xr.Dataset:
    """The Dataset of a finished run (see :func:`simulate`)."""
    import xarray as xr

    sc, lay = res.scenario, res.layout
    sysi = sc.system
    n, ids = lay.n, lay.ids
    m = _metrics.metrics(res)
    per: dict[str, Any] = {"q": [], "qd": [], **{s: [] for s in SIGNALS}}
    sync, ref = [], []
    for k in range(len(ids)):
        q, qd = res.agent_q(k)
        per["q"].append(q)
        per["qd"].append(qd)
        for s in SIGNALS:
            per[s].append(res.signal(s, k))
        e_s, e_r = _metrics.errors(res, k)
        sync.append(e_s)
        ref.append(e_r)
    tav = ("time", "agent", "axis")
    data: dict[str, tuple[tuple[str, ...] | str, np.ndarray]] = {
        k: (tav, np.stack(v, axis=1)) for k, v in per.items()}
    q0, qd0 = res.reference()
    data.update({"q_ref": (("time", "axis"), q0), "qd_ref": (("time", "axis"), qd0),
                 "q_d": (("time", "axis"), res.sig[:, :n]),
                 "r": (("time", "axis"), res.sig[:, n:2 * n]),
                 "error_sync": (("time", "agent"), np.stack(sync, axis=1)),
                 "error_ref": (("time", "agent"), np.stack(ref, axis=1)),
                 "role": ("agent", np.array(["leader" if ld else "follower"
                                             for ld in lay.leader])),
                 "predecessor": ("agent", np.array(lay.pred))})
    for key in AGENT_METRICS:
        data[key] = ("agent", np.array([m["agents"][str(a)][key] for a in ids]))
    ds = xr.Dataset(data, coords={"time": res.t, "agent": np.array(ids),
                                  "axis": list(sysi.q)})
    ds["q"].attrs["units"] = list(sysi.q_units)
    ds["qd"].attrs["units"] = list(sysi.qd_units)
    ds.attrs.update({k: v for k, v in m.items() if k != "agents"})
    ds.attrs.update({"q_labels": list(sysi.q_labels), "qd_labels": list(sysi.qd_labels),
                     "estimates_bounded": int(m["estimates_bounded"])})
    return ds
