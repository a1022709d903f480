"""Shared fixtures: each system is derived once per test session."""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import functools
import json
import os
from pathlib import Path

import pytest

from elsync.derive import systems
from elsync.derive.derivation import Derivation, derive
from elsync.derive.mechanics.lagrange import Dynamics, dynamics

# The check names of the derivation.json contract (issue 2), kept independent of derive/.
CHECK_NAMES = (
    "M_symmetric",
    "M_positive_definite",
    "skew_Mdot_minus_2C",
    "regressor_M",
    "regressor_C",
    "regressor_G",
    "regressor_M2M1",
    "regressor_M2M1C1",
    "regressor_M2M1G1",
    "proposition_1",
    "proposition_2",
    "proposition_2_paper_D2",
    "theorem_1",
    "theorem_1_with_injection",
    "theorem_2",
)


@functools.cache
def derivation(name: str) -> Derivation:
    """The (cached) derivation of a system."""
    return derive(systems.load(name))


@pytest.fixture(scope="session")
def derived():
    """Callable name -> Derivation, cached for the session."""
    return derivation


@functools.cache
def dynamics_of(name: str) -> Dynamics:
    """The (cached) dynamics of a system (no proofs)."""
    return dynamics(systems.load(name))


@pytest.fixture(scope="session")
def dyn_of():
    """Callable name -> Dynamics, cached for the session."""
    return dynamics_of


@pytest.fixture(scope="session")
def mrp_published(tmp_path_factory):
    """``elsync derive spacecraft_mrp --allow-failed-checks`` into a session folder, once (about
    95 s on 2 cores): tests/test_mrp_library.py and the MRP case of tests/test_codegen_b2b.py
    share it. Returns the pipeline's Outcome (``.folder`` is the published tree)."""
    from elsync.derive import pipeline

    root = tmp_path_factory.mktemp("mrp")
    (root / "so").mkdir()
    return pipeline.run("spacecraft_mrp", root, allow_failed=True, force=True,
                        derivation=derivation("spacecraft_mrp"), keep_objects=root / "so")


def casadi_kernels(name: str) -> dict:
    """Kernel C name -> CasADi Function of the registered system ``name`` (the float rules'
    error bounds come from them; derivation cached per test run)."""
    from elsync.derive.codegen.laws import build

    return {f.name(): f for f in build(derivation(name)).functions.values()}


def kernel_libs(folder: Path, fallback: Path):
    """(double, float) KernelLib of a published tree: the shared objects its self-test kept
    (``<root>/so`` beside the tree) or, without them, compiled into ``fallback``."""
    import importlib

    st = importlib.import_module("elsync.derive.codegen.selftest")
    kept = folder.parent / "so"
    out = []
    for single in (False, True):
        so = kept / f"k{32 if single else 64}.so"
        if not so.is_file():
            so = st.shared_object(folder, fallback / so.name, single)
        out.append(st.KernelLib(so, single))
    return tuple(out)


@contextlib.contextmanager
def _exclusive(path: Path):
    """An exclusive advisory lock on ``path`` (across the xdist workers)."""
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


def shared_root(tmp_path_factory) -> Path:
    """A folder every xdist worker of this test run sees (the workers' common base temp)."""
    base = tmp_path_factory.getbasetemp()
    root = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "shared"
    root.mkdir(exist_ok=True)
    return root


@dataclasses.dataclass(frozen=True)
class Published:
    """A tree ``elsync derive NAME --force`` published for this test run: read it, never write
    into it (other tests and workers share it). ``selftest``: the run's self-test figures."""

    folder: Path
    library: str
    failed: list[str]
    selftest: dict


@pytest.fixture(scope="session")
def published(tmp_path_factory):
    """Callable (name, allow_failed=False) -> Published: the system derived, generated and
    self-tested once per test run, shared by every xdist worker (one lock per system)."""
    from elsync.derive import pipeline
    from elsync.derive.errors import ChecksFailedError

    root = shared_root(tmp_path_factory)

    def get(name: str, allow_failed: bool = False) -> Published:
        key = f"{name}{'-override' if allow_failed else ''}"
        record = root / f"{key}.json"
        with _exclusive(root / f".{key}.testlock"):
            if not record.is_file():
                out_root = root / key
                (out_root / "so").mkdir(parents=True, exist_ok=True)
                try:
                    out = pipeline.run(name, out_root, allow_failed=allow_failed, force=True,
                                       derivation=derivation(name),
                                       keep_objects=out_root / "so")
                except ChecksFailedError as err:
                    out = err.outcome
                record.write_text(json.dumps({"folder": str(out.folder), "library": out.library,
                                              "failed": out.failed, "selftest": out.selftest}))
        data = json.loads(record.read_text())
        return Published(Path(data["folder"]), data["library"], data["failed"], data["selftest"])

    return get
