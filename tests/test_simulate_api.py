"""The public ``runtime.simulate`` API: its documented example runs (doctest), and the Dataset
holds exactly the C runtime's numbers."""

from __future__ import annotations

import doctest

import numpy as np
import pytest

import elsync.runtime.api  # noqa: F401 - the module of the doctest
from elsync import runtime
from elsync.runtime.errors import RuntimeElsyncError
from elsync.runtime.scenario import load
from elsync.runtime.simulate import simulate as run


def test_docstring_example_runs() -> None:
    res = doctest.testmod(elsync.runtime.api, verbose=False)
    assert res.attempted >= 5 and res.failed == 0


def test_dataset_matches_result() -> None:
    sc = load("paper_mu100", {"output": {"t_final": 1.0}})
    ds = runtime.simulate(sc)
    res = run(sc)
    k = res.layout.ids.index(5)
    np.testing.assert_array_equal(ds.q.sel(agent=5).values, res.agent_q(k)[0])
    np.testing.assert_array_equal(ds.tau_c.sel(agent=5).values, res.signal("tau_c", k))
    assert ds.attrs["mu"] == 100.0 and ds.attrs["structure"] == sc.structure
    assert list(ds.role.values[:3]) == ["leader"] * 3
    assert float(ds.max_abs_tau_c.sel(agent=5)) == pytest.approx(res.peaks[k, 1])


def test_bad_input_is_typed() -> None:
    with pytest.raises(RuntimeElsyncError):
        runtime.simulate({"system": "spacecraft"}, name="x")
    with pytest.raises(RuntimeElsyncError):
        runtime.simulate("no_such_scenario")
