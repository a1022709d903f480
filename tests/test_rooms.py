"""The rooms of ``derive/`` show the design (issue 20): sub-packages named for what they hold, with
imports pointing one way, and no import cycle between modules at load time.

The order is the design: the exact-arithmetic engine knows nothing of mechanics; regressors are
algebra over it; mechanics builds M, C, G and agents; proofs use all three; the derivation, the
report and code generation sit above the proofs; the pipeline and the command line on top.
``publish`` (locks, staging, provenance) is infrastructure that knows no mathematics.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
D = ROOT / "derive"
LEAVES = {"errors", "version", "resources", "precision", "budget"}  # no derive imports
RANK = {"exact": 1, "publish": 1, "regressors": 2, "mechanics": 3, "proofs": 4,
        "derivation": 5, "checks": 5, "report": 6, "codegen": 6, "fsw": 6.5, "systems": 4,
        "pipeline": 7, "treecheck": 8, "cli": 9, "__init__": 10, "__main__": 10}


def _room(mod: tuple[str, ...]) -> str:
    return mod[0] if mod else "__init__"


def _modules() -> dict[tuple[str, ...], Path]:
    out = {}
    for f in D.rglob("*.py"):
        parts = f.relative_to(D).with_suffix("").parts
        out[parts[:-1] if parts[-1] == "__init__" else parts] = f
    return out


MODULES = _modules()


def _imports(f: Path, load_time_only: bool) -> set[tuple[str, ...]]:
    """The derive modules ``f`` imports (relative or ``elsync.derive.``); with ``load_time_only``
    those run when the module is imported (module level, not under TYPE_CHECKING)."""
    tree = ast.parse(f.read_text())
    here = f.relative_to(D).parent.parts
    nodes = tree.body if load_time_only else list(ast.walk(tree))
    out: set[tuple[str, ...]] = set()
    for node in nodes:
        if not isinstance(node, ast.ImportFrom):
            continue
        if node.level:
            base = here[:len(here) - node.level + 1]
            mod = base + tuple(node.module.split(".") if node.module else ())
        elif node.module and node.module.startswith("elsync.derive"):
            mod = tuple(node.module.split(".")[2:])
        else:
            continue
        for a in node.names:
            out.add(mod + (a.name,) if mod + (a.name,) in MODULES else mod)
    return out


def test_every_room_is_ranked() -> None:
    rooms = {_room(m) for m in MODULES} - LEAVES
    assert rooms <= set(RANK), sorted(rooms - set(RANK))


@pytest.mark.parametrize("mod", sorted(MODULES), ids=lambda m: "/".join(m) or "__init__")
def test_imports_point_down(mod: tuple[str, ...]) -> None:
    """Every import, lazy or not, goes to a leaf, to its own room or to a lower room."""
    room = _room(mod)
    if room in LEAVES:
        assert not _imports(MODULES[mod], load_time_only=False) - {(), ("errors",)}, mod
        return
    for target in _imports(MODULES[mod], load_time_only=False):
        troom = _room(target)
        if troom in LEAVES or troom == room or target == ():
            continue
        assert RANK[troom] < RANK[room] or (room in {"derivation", "checks"} and
                                            troom in {"derivation", "checks"}), (mod, target)


def test_no_import_cycle_at_load_time() -> None:
    graph = {m: _imports(f, load_time_only=True) - {m} for m, f in MODULES.items()}
    state: dict[tuple[str, ...], int] = {}

    def visit(m: tuple[str, ...], path: list[tuple[str, ...]]) -> None:
        state[m] = 1
        for t in graph.get(m, ()):
            if t == ():
                continue
            assert state.get(t) != 1, " -> ".join("/".join(x) for x in path + [t])
            if t not in state:
                visit(t, path + [t])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
