"""A generic runtime (issue 10 item 4): a system other than the spacecraft, derived into a temp
folder (pendulum: bounded, about 15 s), simulates from its layout.json with parameters by name,
labels from the layout, ``--generated DIR``, and a missing generated folder names the make
command. The shipped non-spacecraft scenarios all validate against their systems' layouts when
those are on main (else skipped with the reason)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from elsync.runtime import errors as E
from elsync.runtime.cli import main
from elsync.runtime.metrics import metrics
from elsync.runtime.scenario import SCENARIOS, load
from elsync.runtime.simulate import simulate
from elsync.runtime.system import registered

ROOT = Path(__file__).resolve().parents[1]
SYNC = 1e-2


@pytest.fixture(scope="module")
def pendulum(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("gen")
    proc = subprocess.run([sys.executable, "-m", "elsync", "derive", "pendulum", "--out",
                           str(out), "-q"], cwd=ROOT, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr
    return out / "pendulum"


def test_missing_generated_folder_names_the_make_command(tmp_path: Path) -> None:
    if (ROOT / "generated" / "pendulum" / "layout.json").exists():
        pytest.skip("generated/pendulum exists in this checkout")
    with pytest.raises(E.SystemNotFoundError, match="make derive SYSTEM=pendulum"):
        load("pendulum_network")
    assert main(["simulate", "pendulum_network", "--quiet", "--out",
                 str(tmp_path / "o")]) == 2


def test_pendulum_network_synchronizes(pendulum: Path) -> None:
    sc = load("pendulum_network", generated=pendulum)
    assert sc.system.params == ("theta_1", "theta_2") and sc.system.n == 1
    assert not sc.system.diag_inertia
    np.testing.assert_array_equal(sc.agent(3).params, [0.09, 0.3])  # list in layout order
    np.testing.assert_array_equal(sc.agent(4).params, [0.32, 0.8])  # table by name
    m = metrics(simulate(sc))
    assert m["system"] == "pendulum" and m["window_s"] == 10.0
    for aid, a in m["agents"].items():
        assert a["rms_error_window"] < SYNC and a["final_error_to_reference"] < SYNC, aid
        assert a["max_abs_tau"] <= 5.0 + 1e-12, aid


def test_pendulum_params_errors(pendulum: Path) -> None:
    with pytest.raises(E.ParameterError, match="theta_2"):
        load("pendulum_network", {"agents": [{"id": 1, "params": {"theta_1": 0.25}}],
                                  "edges": [[0, 1]]}, generated=pendulum)
    with pytest.raises(E.ScenarioError, match="agent 1.params.m"):
        load("pendulum_network", {"agents": [{"id": 1, "params": {"theta_1": 0.25,
                                                                   "theta_2": 0.5, "m": 1}}],
                                  "edges": [[0, 1]]}, generated=pendulum)
    with pytest.raises(E.ParameterError, match="inertia"):
        load("pendulum_network", {"agents": [{"id": 1, "inertia": [0.25]}],
                                  "edges": [[0, 1]]}, generated=pendulum)
    with pytest.raises(E.InertiaError, match="agent 1"):
        load("pendulum_network", {"agents": [{"id": 1, "params": [-0.25, 0.5]}],
                                  "edges": [[0, 1]]}, generated=pendulum)


def test_cli_generated_dir_and_labels(pendulum: Path, tmp_path: Path) -> None:
    out = tmp_path / "pend"
    assert main(["simulate", "pendulum_network", "--quiet", "--generated", str(pendulum),
                 "--out", str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["system"] == "pendulum" and m["structure"] in ("full", "masked")
    assert (out / "states.png").is_file() and (out / "inputs_followers.png").is_file()
    from elsync.runtime import plots

    short = {"output": {"t_final": 0.1}, "metrics": {"window": 0.1}}
    res = simulate(load("pendulum_network", short, generated=pendulum))
    lay = json.loads((pendulum / "layout.json").read_text())
    unit = lay["units"]["q"][0]
    want = lay["labels"]["q"][0] + (f" ({unit})" if unit else "")
    assert plots.label(res, False, 0) == want


@pytest.mark.parametrize("name, system", [("arm2_network", "planar_arm2"),
                                          ("spacecraft_mrp", "spacecraft_mrp"),
                                          ("spacecraft_full", "spacecraft_full")])
def test_shipped_system_scenarios_validate(name: str, system: str) -> None:
    assert (SCENARIOS / f"{name}.toml").is_file()
    if system not in registered():
        pytest.skip(f"system {system!r} is not on main yet (derive/systems/{system}.py)")
    folder = ROOT / "generated" / system
    if not (folder / "layout.json").is_file():
        with pytest.raises(E.SystemNotFoundError, match=f"make derive SYSTEM={system}"):
            load(name)
        pytest.skip(f"generated/{system} is not committed (derived on demand)")
    sc = load(name)
    assert sc.system.name == system


def test_pendulum_network_through_the_public_api(pendulum: Path) -> None:
    """runtime.simulate (the notebook API) returns an xarray Dataset of the whole network."""
    import xarray as xr

    from elsync import runtime
    ds = runtime.simulate("pendulum_network", generated=pendulum)
    assert isinstance(ds, xr.Dataset) and ds.attrs["system"] == "pendulum"
    assert ds.q.dims == ("time", "agent", "axis") and ds.sizes["agent"] == 5
    lay = json.loads((pendulum / "layout.json").read_text())
    assert ds.attrs["q_labels"] == lay["labels"]["q"] and ds.q.attrs["units"] == lay["units"]["q"]
    assert float(ds.time[-1]) == 60.0
    assert bool((ds.rms_error_window < SYNC).all()) and bool((abs(ds.tau) <= 5.0 + 1e-12).all())
    assert ds.role.sel(agent=5).item() == "follower" and ds.predecessor.sel(agent=5).item() == 4


def test_an_unproved_structure_is_refused_unless_opted_in() -> None:
    """spacecraft_full: Theorems 1 and 2 fail under `masked` (non-diagonal inertia). layout.json
    and the header say so; the scenario loader refuses it with a typed error naming the checks,
    and runs it when `allow_unproved = true`, recording the checks in metrics.json."""
    import json

    from elsync.runtime.errors import ScenarioError, UnprovedStructureError
    from elsync.runtime.simulate import simulate

    gen = Path(__file__).resolve().parents[1] / "generated" / "spacecraft_full"
    lay = json.loads((gen / "layout.json").read_text())
    assert lay["unproved"] == {"masked": ["theorem_1", "theorem_2"]}
    head = (gen / "spacecraft_full.h").read_text()
    assert "#define SPACECRAFT_FULL_STRUCTURE_FULL_PROVED 1" in head
    assert "#define SPACECRAFT_FULL_STRUCTURE_MASKED_PROVED 0" in head
    with pytest.raises(UnprovedStructureError) as ex:
        load("spacecraft_full", {"estimates": {"structure": "masked"}})
    assert ex.value.item == "estimates.structure" and ex.value.checks == ["theorem_1", "theorem_2"]
    with pytest.raises(ScenarioError) as ex:
        load("spacecraft_full", {"estimates": {"structure": "masked", "allow_unproved": "yes"}})
    assert ex.value.item == "estimates.allow_unproved"
    sc = load("spacecraft_full", {"estimates": {"structure": "masked", "allow_unproved": True},
                                  "output": {"t_final": 0.05}})
    assert sc.unproved == ("theorem_1", "theorem_2")
    assert metrics(simulate(sc))["unproved_checks"] == ["theorem_1", "theorem_2"]
    proved = load("spacecraft_full", {"output": {"t_final": 0.05}})
    assert proved.structure == "full" and proved.unproved == ()
    spacecraft = json.loads((gen.parent / "spacecraft" / "layout.json").read_text())
    assert spacecraft["unproved"] == {}
