"""layout.json against the compiled structs, and the numeric kernels (mass_matrix, ideal_leader,
ideal_follower) of the C library back to back against the SymPy derivation."""

from __future__ import annotations

import ctypes
import json
import subprocess

import numpy as np
import pytest
import sympy as sp
from conftest import derivation

from elsync.derive.codegen import toolchain
from elsync.derive.codegen.selftest import shared_object

SYSTEMS = ("spacecraft", "pendulum", "spacecraft_full")
OK, E_NULL, E_NONFINITE, E_PARAM = 0, 1, 2, 8


@pytest.fixture(scope="module", params=SYSTEMS)
def env(request, tmp_path_factory):
    """(derivation, published tree, wrapper library, layout) of the system (the test run's
    shared tree, tests/conftest.py: read only)."""
    name = request.param
    der = derivation(name)
    folder = request.getfixturevalue("published")(name).folder
    so = tmp_path_factory.mktemp(f"layout_{name}")
    lib = ctypes.CDLL(str(shared_object(folder, so / "w64.so", False)))
    layout = json.loads((folder / "layout.json").read_text())
    return der, folder, lib, layout


def _offsets_program(name: str, layout: dict) -> str:
    lines = [f'#include <stdio.h>\n#include <stddef.h>\n#include "{name}.h"\nint main(void) {{']
    for role in ("leader", "follower"):
        t = f"{name}_{role}_t"
        lines.append(f'  printf("{role} size %d\\n", (int)(sizeof({t}) / sizeof({name}_real)));')
        for m in layout[role]["members"]:
            lines.append(f'  printf("{role} {m["name"]} %d %d\\n", '
                         f'(int)(offsetof({t}, {m["name"]}) / sizeof({name}_real)), '
                         f'(int)(sizeof((({t} *)0)->{m["name"]}) / sizeof({name}_real)));')
    for kind, t in (("gains", f"{name}_gains_t"), ("limits", f"{name}_limits_t")):
        for m in layout[kind]:
            member = m["name"]
            lines.append(f'  printf("{kind} {member} %d %d\\n", '
                         f'(int)(offsetof({t}, {member}) / sizeof({name}_real)), '
                         f'(int)(sizeof((({t} *)0)->{member}) / sizeof({name}_real)));')
    lines.append("  return 0;\n}\n")
    return "\n".join(lines)


def test_layout_matches_compiled_structs(env, tmp_path):
    der, folder, _, layout = env
    name = der.spec.name
    assert layout["schema"] == "elsync.layout/1" and layout["system"] == name
    assert layout["n"] == der.spec.n
    assert layout["parameters"] == [p.name for p in der.spec.parameters]
    assert layout["q"] == [s.name for s in der.spec.q]
    assert layout["default_structure"] == "full" and layout["structures"] == ["full", "masked"]
    src = tmp_path / "offsets.c"
    src.write_text(_offsets_program(name, layout))
    exe = tmp_path / "offsets"
    subprocess.run(["gcc", *toolchain.STRICT, "-I", str(folder), str(src), "-o",
                    str(exe)], check=True)
    got = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.split("\n")
    table = {tuple(ln.split()[:2]): [int(x) for x in ln.split()[2:]] for ln in got if ln}
    for role in ("leader", "follower"):
        assert table[(role, "size")] == [layout[role]["size"]]
        off = 0
        for m in layout[role]["members"]:
            assert table[(role, m["name"])] == [m["offset"], m["size"]], (role, m)
            assert m["offset"] == off  # members in order, no padding
            off += m["size"]
            if "mask" in m:
                assert m["size"] == m["rows"] * m["cols"]
                assert m["mask"]["full"] == [1] * m["size"]
                assert set(m["mask"]["masked"]) <= {0, 1} and len(m["mask"]["masked"]) == m["size"]
        assert off == layout[role]["size"]
    for kind in ("gains", "limits"):
        off = 0
        for m in layout[kind]:
            assert table[(kind, m["name"])] == [off, m["size"]], (kind, m)
            off += m["size"]


def test_masked_masks_are_the_regressor_patterns(env):
    der, _, _, layout = env
    regs = {**der.regressors, **der.follower_regressors()}
    for role in ("leader", "follower"):
        for m in layout[role]["members"]:
            if "regressor" not in m:
                continue
            mask = regs[m["regressor"]].mask
            want = [int(mask[r, c]) for c in range(m["cols"]) for r in range(m["rows"])]
            assert m["mask"]["masked"] == want, m["name"]


def _arr(x):
    return np.ascontiguousarray(x, dtype=np.float64)


def _ptr(a):
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


def _points(der, rng, count):
    spec = der.spec
    nominal = np.array([float(spec.nominal[p]) for p in spec.parameters])
    for _ in range(count):
        yield nominal * rng.uniform(0.5, 2.0, nominal.size), rng.uniform(-1.5, 1.5, spec.n)


def _close(got, want, what):
    scale = max(float(np.max(np.abs(want))), 1e-300)
    assert float(np.max(np.abs(got - want))) <= 1e-13 * scale, (what, got, want)


def test_numeric_kernels_match_sympy(env):
    der, _, lib, layout = env
    spec, n = der.spec, der.spec.n
    M_f = sp.lambdify([spec.parameters, spec.q], der.dynamics.M)
    lead_theta = {f"Theta_{k}": sp.lambdify([spec.parameters], der.regressors[r].Theta)
                  for k, r in (("M", "M"), ("C", "C"), ("G", "G")) if der.regressors[r].m}
    fregs = der.follower_regressors()
    fl, ld = der.follower, der.leader
    keys = {m["name"]: m["regressor"] for m in layout["follower"]["members"] if "regressor" in m}
    foll_theta = {nm: sp.lambdify([fl.parameters, ld.parameters], fregs[r].Theta)
                  for nm, r in keys.items()}
    rng = np.random.default_rng(3)
    pts = list(_points(der, rng, 40))
    for k, (p, q) in enumerate(pts):
        M = np.zeros(n * n)
        assert lib[f"{spec.name}_mass_matrix"](_ptr(_arr(p)), _ptr(_arr(q)), _ptr(M)) == OK
        want_M = np.asarray(M_f(p, q), float)
        _close(M, want_M.ravel(order="F"), "M")
        est = np.full(layout["leader"]["size"], 7.0)
        assert lib[f"{spec.name}_ideal_leader"](_ptr(_arr(p)), _ptr(_arr(q)), _ptr(est)) == OK
        for m in layout["leader"]["members"]:
            part = est[m["offset"]:m["offset"] + m["size"]]
            if m["name"] == "K_tau":
                _close(part, np.linalg.inv(want_M).ravel(order="F"), "K_tau*")
            elif m["name"] in ("qm", "qdm"):
                assert not part.any()
            else:
                _close(part, np.asarray(lead_theta[m["name"]](p), float).ravel(order="F"),
                       m["name"])
        p_i, q_i = pts[(k + 1) % len(pts)]
        est = np.full(layout["follower"]["size"], 7.0)
        assert lib[f"{spec.name}_ideal_follower"](_ptr(_arr(p)), _ptr(_arr(p_i)), _ptr(_arr(q)),
                                                  _ptr(_arr(q_i)), _ptr(est)) == OK
        for m in layout["follower"]["members"]:
            part = est[m["offset"]:m["offset"] + m["size"]]
            if m["name"] == "K_tau":
                want = np.asarray(M_f(p_i, q_i), float) @ np.linalg.inv(want_M)
                _close(part, want.ravel(order="F"), "K_tau_j*")
            else:
                want = np.asarray(foll_theta[m["name"]](p, p_i), float)
                _close(part, want.ravel(order="F"), m["name"])


def test_numeric_kernels_refuse_bad_parameters(env):
    der, _, lib, layout = env
    spec, n = der.spec, der.spec.n
    p = np.array([float(spec.nominal[s]) for s in spec.parameters])
    q = np.zeros(n)
    for k in range(p.size):
        for bad in (0.0, -abs(p[k])):
            pb = p.copy()
            pb[k] = bad
            M = np.full(n * n, 7.0)
            st = lib[f"{spec.name}_mass_matrix"](_ptr(_arr(pb)), _ptr(_arr(q)), _ptr(M))
            # a parameter that M does not need to be positive (e.g. a link length) may keep it PD
            want = np.asarray(sp.lambdify([spec.parameters, spec.q], der.dynamics.M)(pb, q), float)
            pd = bool(np.all(np.linalg.eigvalsh(want) > 0))
            assert st == (OK if pd else E_PARAM), (spec.parameters[k], bad, st)
            if not pd:
                assert np.all(M == 7.0)  # not written
                est = np.full(layout["leader"]["size"], 7.0)
                assert lib[f"{spec.name}_ideal_leader"](_ptr(_arr(pb)), _ptr(_arr(q)),
                                                        _ptr(est)) == E_PARAM
                assert np.all(est == 7.0)
                x = np.zeros(2 * n)
                dx = np.full(2 * n, 7.0)
                assert lib[f"{spec.name}_plant"](_ptr(x), _ptr(_arr(np.zeros(n))), _ptr(_arr(pb)),
                                                 _ptr(dx)) == E_PARAM
                assert np.all(dx == 7.0)
    pb = p.copy()
    pb[0] = np.nan
    assert lib[f"{spec.name}_mass_matrix"](_ptr(_arr(pb)), _ptr(_arr(q)),
                                           _ptr(np.zeros(n * n))) == E_NONFINITE
    assert lib[f"{spec.name}_mass_matrix"](None, _ptr(_arr(q)), _ptr(np.zeros(n * n))) == E_NULL
