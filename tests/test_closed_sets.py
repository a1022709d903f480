"""Each closed set has one home and crosses the language boundary as data (issue 20): the
estimate structures (derive/regressors/structure.py -> layout.json -> the C enum and mask tables ->
the runtime), the integrators (runtime/csrc/integrators.c's table, read by Python and checked
against the compiled library), the gain row (layout.json's ordered members) and els_create's
configuration (runtime/csrc/config.def)."""

from __future__ import annotations

import ctypes
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from elsync.derive.codegen import toolchain
from elsync.derive.regressors import structure
from elsync.runtime import integrators, native
from elsync.runtime.errors import SimulationError, SystemNotFoundError
from elsync.runtime.scenario import load
from elsync.runtime.simulate import ROW_MEMBERS, config, gain_rows, simulate
from elsync.runtime.system import load_system

ROOT = Path(__file__).resolve().parents[1]
GEN = ROOT / "generated" / "spacecraft"


def test_structure_codes_are_the_order_of_one_list() -> None:
    header = (GEN / "spacecraft.h").read_text()
    lay = json.loads((GEN / "layout.json").read_text())
    assert lay["structures"] == list(structure.STRUCTURES)
    for code, name in enumerate(structure.STRUCTURES):
        assert re.search(rf"SPACECRAFT_STRUCTURE_{name.upper()} = {code}\b", header), name
        assert structure.code(name) == code
    assert f"#define SPACECRAFT_N_STRUCTURES {len(structure.STRUCTURES)} " in header


def test_mask_init_fills_the_layout_patterns_and_refuses_other_codes(tmp_path: Path) -> None:
    from elsync.derive.codegen.selftest import shared_object

    lib = ctypes.CDLL(str(shared_object(GEN, tmp_path / "w.so", False)))
    lay = json.loads((GEN / "layout.json").read_text())
    members = [m for m in lay["leader"]["members"] if "mask" in m]
    size = sum(m["size"] for m in members)
    buf = np.full(size, -1.0)
    for code, name in enumerate(structure.STRUCTURES):
        assert lib.spacecraft_leader_mask_init(code, buf.ctypes.data_as(ctypes.c_void_p)) == 0
        assert buf.tolist() == [v for m in members for v in m["mask"][name]]
    for bad in (-1, len(structure.STRUCTURES)):
        assert lib.spacecraft_leader_mask_init(bad, buf.ctypes.data_as(ctypes.c_void_p)) == 10


def test_integrator_table_is_read_from_its_c_file_and_matches_the_library() -> None:
    assert integrators.names() == ("dopri5", "rk4")
    lib = native.load("spacecraft")
    integrators.check_library(lib)  # raises on a difference
    lib.els_integrator_name.restype = ctypes.c_char_p
    assert [lib.els_integrator_name(i).decode() for i in range(lib.els_integrator_count())] \
        == list(integrators.names())
    assert lib.els_integrator_name(lib.els_integrator_count()) is None


def test_scenario_methods_come_from_the_table() -> None:
    from elsync.runtime.errors import ScenarioError

    with pytest.raises(ScenarioError) as err:
        load("paper_mu1", {"integrator": {"method": "euler"}})
    for name in integrators.names():
        assert name in str(err.value)


def test_gain_row_follows_layout_order(tmp_path: Path) -> None:
    sc = load("paper_mu1")
    lay = json.loads((GEN / "layout.json").read_text())
    want = [(e["name"], e["size"]) for e in lay["gains"] + lay["limits"]]
    assert list(sc.system.gain_row) == want and ROW_MEMBERS >= {n for n, _ in want}
    row = gain_rows(sc)[1]
    assert row[0] == sc.k_p and row[2] == sc.Q  # k_p, k_v, Q, ...
    # a layout that names a member this runtime cannot fill is refused, naming it
    copy = tmp_path / "spacecraft"
    shutil.copytree(GEN, copy)
    bad = json.loads((copy / "layout.json").read_text())
    bad["limits"].append({"name": "zeta", "size": 1})
    (copy / "layout.json").write_text(json.dumps(bad))
    with pytest.raises(SystemNotFoundError, match="zeta"):
        load_system(copy)


def test_config_struct_comes_from_config_def() -> None:
    lib = native.load("spacecraft")
    assert lib.els_config_size() == ctypes.sizeof(native.config_type())
    names = [n for _, _, n in native.config_fields()]
    sc = load("paper_mu1", {"output": {"t_final": 0.5}})
    cfg = config(sc)
    assert sorted(cfg) == sorted(names)
    native.Network(lib, cfg).close()
    for field, value in (("n_gains", cfg["n_gains"] + 1), ("n_params", 2), ("integrator", 2),
                         ("structure", len(structure.STRUCTURES))):
        with pytest.raises(SimulationError, match="els_create"):
            native.Network(lib, {**cfg, field: value})
    with pytest.raises(SimulationError, match="ref missing"):
        native.Network(lib, {k: v for k, v in cfg.items() if k != "ref"})
    assert simulate(sc).stats["accepted"] > 0


def test_one_home_of_the_c_flags() -> None:
    """The strict flags appear in one Python module; the generated Makefile renders them."""
    mk = (GEN / "Makefile").read_text()
    assert f"STRICT := {' '.join(toolchain.STRICT)}" in mk
    assert f"OPT ?= {' '.join(toolchain.OPT)}" in mk
    strict = '"-Wall", "-Wextra", ' + '"-Werror"'  # split: this file is not a holder
    holders = sorted(p.relative_to(ROOT).as_posix() for p in ROOT.glob("**/*.py")
                     if ".venv" not in p.parts and strict in p.read_text())
    assert holders == ["derive/codegen/toolchain.py"], holders


def test_one_name_per_quantity() -> None:
    """Each gain and limit has one name from the scenario's TOML key to the C member: the layout
    table (codegen.layout), the scenario's sections and fields, the committed header's structs,
    layout.json, the kernels' CasADi inputs and the SymPy Gains/Limits of the closed loop."""
    import dataclasses

    from elsync.derive.codegen.layout import GAINS, LIMITS
    from elsync.derive.proofs.closedloop import Gains, Limits
    from elsync.runtime.scenario import SECTIONS, Scenario

    gains, limits = [q.name for q in GAINS], [q.name for q in LIMITS]
    assert set(gains) == SECTIONS["gains"] and set(limits) == SECTIONS["limits"] | {"m_min"}
    fields = {f.name for f in dataclasses.fields(Scenario)}
    assert set(gains) | set(limits) - {"m_min"} <= fields
    lay = json.loads((GEN / "layout.json").read_text())
    assert [e["name"] for e in lay["gains"]] == gains
    assert [e["name"] for e in lay["limits"]] == limits
    header = (GEN / "spacecraft.h").read_text()
    for struct, names in (("gains", gains), ("limits", limits)):
        body = re.search(r"typedef struct \{([^{}]*)\} spacecraft_" + struct + "_t;", header)
        assert body is not None
        members = re.findall(r"spacecraft_real (\w+)", body.group(1))
        assert members == names, (struct, members)
    from elsync.derive import systems
    from elsync.derive.codegen.laws import build
    from elsync.derive.derivation import derive

    laws = build(derive(systems.load("pendulum")))
    ins = set(laws.functions["leader_control_rates"].name_in())
    assert set(gains) | {"tau_max", "delta", "mu"} <= ins, sorted(ins)
    sym = {f.name for f in dataclasses.fields(Gains)} | {f.name for f in dataclasses.fields(Limits)}
    assert set(gains) <= sym and {"tau_max", "delta", "mu"} <= sym
    g = Gains.symbols(3)
    assert [str(getattr(g, k)) for k in ("k_p", "k_v", "S", "Q")] == ["k_p", "k_v", "S", "Q"]
