"""A run streamed to disk in chunks: memory bounded by a setting, not by agents x samples.

``simulate`` keeps every sample of y (D doubles) and of the signals in memory: 60 s of 7 000
agents at the default output step would need ~24 GB. ``stream`` writes the run chunk by chunk
into ``<out>/trajectories.zarr`` (a Zarr store that xarray opens lazily, one Dask chunk per
written block) next to ``metrics.json``, in a marked folder published whole or not at all
(``runtime.publish``: nothing half-written, nothing of the user's replaced). What it keeps in
memory is one block of samples, sized by ``[output] buffer_mb`` (default 256 MB) and at most
``[output] chunk`` seconds; ``[output] dt`` selects the output step and ``[output]
estimates_every`` keeps the full state (estimates included) only every k-th sample.

The store: root group with coordinates ``time``, ``agent``, ``axis`` and variables ``q``,
``qd``, ``tau_ad``, ``tau_c``, ``tau``, ``u`` (time, agent, axis), ``q_ref``, ``qd_ref``,
``q_d``, ``r`` (time, axis), ``error_sync``, ``error_ref`` (time, agent: the error norms of
``runtime.metrics``), ``peaks`` (agent, peak) and the run's statistics in ``attrs``;
group ``estimates``: the whole state ``y`` (time, state) every ``estimates_every`` samples, with
each agent's offset and block length in ``attrs`` (the layout of ``runtime.simulate.layout``).

>>> import tempfile, pathlib
>>> from elsync.runtime.scenario import load
>>> sc = load("paper_mu1", {"output": {"t_final": 0.5, "estimates_every": 10}})
>>> d = pathlib.Path(tempfile.mkdtemp()) / "run"
>>> summary = stream(sc, d)
>>> ds = open_run(d)
>>> ds.q.dims, ds.sizes["time"], ds.sizes["agent"]
(('time', 'agent', 'axis'), 51, 6)
>>> open_estimates(d).sizes["time"]
6
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from . import native, publish
from .errors import OutputError
from .metrics import error_columns, norms
from .scenario import Scenario
from .simulate import Layout, initial_state, layout
from .simulate import config as net_config

if TYPE_CHECKING:
    import xarray as xr

STORE = "trajectories.zarr"
SIGNALS = ("tau_ad", "tau_c", "tau", "u")
ERRORS = ("error_sync", "error_ref")  # runtime.metrics' error norms (time, agent)
# Zarr format 2: its string coordinates (axis, peak names) have a stable specification there.
ZARR: dict[str, Any] = {"consolidated": True, "zarr_format": 2}
PEAKS = ("max_abs_tau_ad", "max_abs_tau_c", "max_abs_tau", "max_abs_u", "saturated_time")


def block_samples(sc: Scenario, state: int, signals: int) -> int:
    """Samples per written block: at most ``output.chunk`` seconds and, with the copies the
    block is written from (about three), within ``output.buffer_mb``."""
    per_chunk = max(1, int(round(sc.chunk / sc.dt_out)))
    per_mb = int(sc.buffer_mb * 2 ** 20 // (3 * 8 * (state + signals)))
    return max(1, min(per_chunk, per_mb))


class _Indices:
    """Fancy indices from a block of y (m, D) and of the signals (m, S) to the named arrays."""

    def __init__(self, sc: Scenario, lay: Layout) -> None:
        n, N = lay.n, len(lay.ids)
        ax = np.arange(n)
        off = np.array(lay.off)[:, None]
        self.q, self.qd = off + ax, off + n + ax                     # (N, n)
        base = 2 * n + 4 * n * np.arange(N)[:, None]
        self.sig = {s: base + j * n + ax for j, s in enumerate(SIGNALS)}
        self.n = n
        own, target, ref = error_columns(lay, sc)
        self.err = (np.concatenate([own, own]), np.concatenate([target, ref]), N)


def _block(ix: _Indices, t: np.ndarray, Y: np.ndarray, S: np.ndarray) -> dict[str, Any]:
    n = ix.n
    tav, ta = ("time", "agent", "axis"), ("time", "axis")
    data: dict[str, Any] = {"q": (tav, Y[:, ix.q]), "qd": (tav, Y[:, ix.qd])}
    data.update({s: (tav, S[:, i]) for s, i in ix.sig.items()})
    data.update({"q_ref": (ta, Y[:, :n]), "qd_ref": (ta, Y[:, n:2 * n]),
                 "q_d": (ta, S[:, :n]), "r": (ta, S[:, n:2 * n])})
    own, target, N = ix.err  # the error norms of runtime.metrics (same columns, same bits)
    both = norms(Y, own, target, n)
    data.update({"error_sync": (("time", "agent"), both[:, :N]),
                 "error_ref": (("time", "agent"), both[:, N:])})
    return data


def _skeleton(store: Path, sc: Scenario, lay: Layout, t_s: np.ndarray, per: int) -> None:
    """Every array of the store at its full size (metadata only: xarray with lazy zeros), so
    that each block is one chunk-aligned slice write."""
    import dask.array as da
    import xarray as xr

    K, N, n = t_s.size, len(lay.ids), lay.n
    size = {"time": K, "agent": N, "axis": n}
    dims = [(("q", "qd", *SIGNALS), ("time", "agent", "axis")),
            (("q_ref", "qd_ref", "q_d", "r"), ("time", "axis")), (ERRORS, ("time", "agent"))]
    data = {v: (d, da.zeros(tuple(size[x] for x in d),
                            chunks=(per, *(size[x] for x in d[1:]))))
            for names, d in dims for v in names}
    data["peaks"] = (("agent", "peak"), da.zeros((N, len(PEAKS)), chunks=(N, len(PEAKS))))
    xr.Dataset(data, coords={"time": t_s, "agent": np.array(lay.ids), "axis": list(sc.system.q),
                             "peak": list(PEAKS)}).to_zarr(store, compute=False, mode="w-", **ZARR)
    every = sc.estimates_every
    te = t_s[::every]
    per_e = max(1, per // every)
    xr.Dataset({"y": (("time", "state"), da.zeros((te.size, lay.state_size),
                                                chunks=(per_e, lay.state_size)))},
               coords={"time": te},
               attrs={"offsets": [int(o) for o in lay.off],
                      "est_len": [int(e) for e in lay.est_len], "n": n,
                      "estimates_every": every}).to_zarr(store, group="estimates",
                                                         compute=False, mode="w-", **ZARR)


def _write(store: Path, sc: Scenario, progress: bool) -> dict[str, Any]:
    """Run ``sc`` and write its blocks into ``store``; the summary (statistics, peaks)."""
    import zarr

    lay = layout(sc)
    lib = native.load(sc.system.name, sc.system.folder)
    net = native.Network(lib, net_config(sc))
    K = sc.n_samples
    t_s = np.arange(K) * sc.dt_out
    per = block_samples(sc, net.state_size, net.signal_size)
    Y = np.empty((per, net.state_size))
    S = np.empty((per, net.signal_size))
    ix = _Indices(sc, lay)
    every = sc.estimates_every
    _skeleton(store, sc, lay, t_s, per)
    root: Any = zarr.open_group(store, mode="r+", zarr_format=2)
    names = ("q", "qd", *SIGNALS, "q_ref", "qd_ref", "q_d", "r", *ERRORS)
    arrays: dict[str, Any] = {v: root[v] for v in names}
    est: Any = root["estimates"]["y"]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=K - 1, unit="sample", desc=sc.name, leave=False)
    y = initial_state(sc)
    t, k0 = 0.0, 0
    t0 = time.perf_counter()
    try:
        while k0 < K:
            k1 = min(K, k0 + per)
            m = k1 - k0
            if k0 == 0:  # the initial sample, then the run to the block's last sample
                Y[0] = y
                S[0] = net.eval(0.0, y)[1]
                if m > 1:
                    t = net.run(y, t, t_s[1:k1], Y[1:m], S[1:m])
            else:
                t = net.run(y, t, t_s[k0:k1], Y[:m], S[:m])
            for v, (_, block) in _block(ix, t_s[k0:k1], Y[:m], S[:m]).items():
                arrays[v][k0:k1] = block
            rows = np.flatnonzero((np.arange(k0, k1) % every) == 0)
            if rows.size:
                j0 = (k0 + rows[0]) // every
                est[j0:j0 + rows.size] = Y[rows]
            if bar is not None:
                bar.update(m - 1 if k0 == 0 else m)
            k0 = k1
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t0
    stats, peaks = net.stats(), net.peaks()
    last_sync, last_ref = root["error_sync"][K - 1], root["error_ref"][K - 1]
    net.close()
    summary = {"scenario": sc.name, "system": sc.system.name, "structure": sc.structure,
               "samples": K, "dt": sc.dt_out, "estimates_every": every,
               "block_samples": per, "wall_s": wall, "stats": stats,
               "agents": {str(a): {**dict(zip(PEAKS, map(float, peaks[i]), strict=True)),
                                   "final_error": float(last_sync[i]),
                                   "final_error_to_reference": float(last_ref[i])}
                          for i, a in enumerate(lay.ids)}}
    root["peaks"][:] = peaks
    root.attrs.update({k: v for k, v in summary.items() if k != "agents"})
    zarr.consolidate_metadata(store, zarr_format=2)
    return summary


def stream(sc: Scenario, out_dir: Path, *, progress: bool | None = None,
           root: Path | None = None) -> dict[str, Any]:
    """Run ``sc`` into ``out_dir`` (``trajectories.zarr`` and ``metrics.json``, published whole);
    returns the summary written to ``metrics.json``. ``out_dir`` must be new, empty or
    elsync's (``runtime.publish.check_target``) and, with ``root``, inside ``root``."""
    target = publish.inside(out_dir, root) if root is not None else Path(out_dir)
    target = publish.check_target(target)
    if progress is None:
        progress = sys.stderr.isatty()
    with publish.building(target) as tmp:
        summary = _write(tmp / STORE, sc, progress)
        (tmp / "metrics.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def _store(path: Path) -> Path:
    p = Path(path)
    store = p / STORE if (p / STORE).is_dir() else p
    if not store.is_dir():
        raise OutputError(p, f"no {STORE} here (write one with elsync simulate --stream)")
    return store


def open_run(path: Path) -> xr.Dataset:
    """The streamed run at ``path`` (its folder or its store) as a lazy ``xarray.Dataset``."""
    import xarray as xr

    return xr.open_zarr(_store(path), consolidated=True)


def open_estimates(path: Path) -> xr.Dataset:
    """The decimated whole state ``y`` (time, state) of the streamed run at ``path``, lazily."""
    import xarray as xr

    return xr.open_zarr(_store(path), group="estimates", consolidated=True)
