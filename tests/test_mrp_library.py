"""spacecraft_mrp end to end (issue 10): its cross-agent regressors are formed and proved
(derive/proofs/cross_form.py), so `elsync derive spacecraft_mrp --allow-failed-checks` publishes a C
library (Theorems 1 and 2 fail, findings 6-7: the recorded override) that compiles under the
strict flags and matches CasADi bit for bit on the golden vectors (the pipeline's self-test, 0
ULP), and the shipped scenario runs on it. Slow: one derivation and one library (about 3 min on
2 cores: the cross-agent phi make the follower kernel about 0.9 MB of C), one session fixture
shared with tests/test_codegen_b2b.py."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from elsync.derive import pipeline
from elsync.runtime import simulate

NAME = "spacecraft_mrp"
# one worker builds the session's MRP library for both modules (tests/conftest.py)
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("mrp")]


@pytest.fixture(scope="module")
def run(mrp_published) -> pipeline.Outcome:
    """The session's published library (tests/conftest.py, shared with test_codegen_b2b)."""
    assert mrp_published.library == "generated", mrp_published
    return mrp_published


@pytest.fixture(scope="module")
def folder(run) -> Path:
    return run.folder


def test_library_is_published_under_the_recorded_override(run, folder: Path) -> None:
    assert run.selftest["max_ulp"] == 0 and run.selftest["kernels"] == 9
    assert run.selftest["golden_vectors"] >= 9 * 100
    man = json.loads((folder / "manifest.json").read_text())
    assert man["library"] == "generated"
    assert sorted(man["failed_checks"]) == ["theorem_1", "theorem_2"]
    assert man["override"] == {"allow_failed_checks": ["theorem_1", "theorem_2"]}
    der = json.loads((folder / "derivation.json").read_text())
    for k in ("M2M1", "M2M1C1", "M2M1G1"):
        assert der["checks"][f"regressor_{k}"]["holds"] is True
        assert der["regressors"][k]["exists"] is True
    big = der["regressors"]["M2M1C1"]
    assert big["phi"] is None and big["phi_terms"] > 20_000  # not written (MAX_REPORT_TERMS)
    lay = json.loads((folder / "layout.json").read_text())
    blocks = {m["regressor"]: m["size"] for m in lay["follower"]["members"] if "regressor" in m}
    assert blocks["M2M1"] == 3 * 27 and blocks["M2M1C1"] == 3 * 63
    assert "M2M1G1" not in blocks  # G = 0: an empty block is omitted


def test_shipped_scenario_runs_and_tracks(folder: Path) -> None:
    """A 5 s horizon of the shipped scenario (the 60 s figures are in docs/runtime.md)."""
    ds = simulate(NAME, generated=folder, overrides={"output": {"t_final": 5.0},
                                                      "metrics": {"window": 1.0}})
    assert ds.attrs["system"] == NAME and ds.attrs["unproved_checks"] == ["theorem_1",
                                                                          "theorem_2"]
    assert ds.sizes["agent"] == 6 and float(ds.time[-1]) == 5.0
    for v in ("q", "qd", "tau"):
        assert np.isfinite(ds[v].values).all(), v
    assert float(np.abs(ds.tau).max()) <= 1.0 + 1e-12  # tau_max
    err = ds.error_sync.values
    assert err[-1].max() < err[0].max() or err[0].max() == 0  # errors shrink from the start
