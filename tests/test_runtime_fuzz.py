"""Property-based fuzz of the scenario loader (Hypothesis): every input either loads or raises
the project's typed error (derive.errors.ElsyncError) -- never another exception.

Bounded in ``make test`` (ELSYNC_FUZZ_EXAMPLES unset: 80 inputs per property, a few seconds);
``make fuzz`` runs FUZZ_EXAMPLES (default 20 000) per property and prints Hypothesis's counts.
"""

from __future__ import annotations

import copy
import os
import tempfile
import tomllib
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from elsync.derive.errors import ElsyncError
from elsync.runtime.scenario import SCENARIOS, Scenario, from_dict, load

EXAMPLES = int(os.environ.get("ELSYNC_FUZZ_EXAMPLES", "80"))
# `make test`: the same bounded examples every run (CI must not depend on the draw);
# `make fuzz` (ELSYNC_FUZZ_EXAMPLES set) explores new random inputs each time.
FUZZ = settings(max_examples=EXAMPLES, deadline=None, database=None,
                derandomize="ELSYNC_FUZZ_EXAMPLES" not in os.environ,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
BASE = tomllib.loads((SCENARIOS / "paper_mu1.toml").read_text())

# No subnormals: in the full suite some earlier test leaves FTZ/DAZ set in the pytest process
# (process-wide; which one is not pinned down yet), after which Hypothesis cannot draw them.
scalars = st.one_of(
    st.none(), st.booleans(), st.integers(min_value=-(2 ** 70), max_value=2 ** 70),
    st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=False), st.text(max_size=12),
    st.sampled_from(["full", "masked", "paper", "rk4", "dopri5", "zero", "truth_fraction",
                     "spacecraft", "..", "/", "J_x"]))
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=5), st.dictionaries(st.text(max_size=8), inner, max_size=4)),
    max_leaves=12)
KEYS = [(sec, k) for sec, d in BASE.items() if isinstance(d, dict) for k in d] + \
    [(None, k) for k in BASE if not isinstance(BASE[k], (dict, list))] + \
    [(None, "edges"), (None, "agents"), ("estimates", "structure"), ("metrics", "window"),
     ("integrator", "hmin"), ("integrator", "hmax"), ("integrator", "max_steps")]


@st.composite
def mutated(draw) -> dict:
    """The paper scenario with a few keys replaced, deleted or added, agents perturbed."""
    raw = copy.deepcopy(BASE)
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["replace", "delete", "add", "agent", "edge"]))
        sec, key = draw(st.sampled_from(KEYS))
        holder = raw if sec is None else raw.setdefault(sec, {})
        if not isinstance(holder, dict):
            continue
        if kind == "replace":
            holder[key] = draw(values)
        elif kind == "delete":
            holder.pop(key, None)
        elif kind == "add":
            holder[draw(st.text(max_size=6))] = draw(values)
        elif kind == "agent" and isinstance(raw.get("agents"), list) and raw["agents"]:
            a = draw(st.sampled_from(raw["agents"]))
            if isinstance(a, dict):
                a[draw(st.sampled_from(["id", "inertia", "params", "q0", "qd0", "x"]))] = \
                    draw(values)
        elif kind == "edge" and isinstance(raw.get("edges"), list):
            raw["edges"].append(draw(values))
    return raw


def _check(raw: object, name: object) -> None:
    try:
        sc = from_dict(raw, name)  # type: ignore[arg-type]
    except ElsyncError:
        return
    assert isinstance(sc, Scenario)


@FUZZ
@given(mutated(), st.one_of(st.just("fuzz"), st.text(max_size=6)))
def test_mutated_dicts_load_or_raise_typed(raw: dict, name: str) -> None:
    _check(raw, name)


@FUZZ
@given(values)
def test_arbitrary_values_raise_typed(raw) -> None:
    _check(raw, "fuzz")


def _load_bytes(data: bytes) -> None:
    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "f.toml"
        f.write_bytes(data)
        try:
            load(str(f))
        except ElsyncError:
            pass


@FUZZ
@given(st.binary(max_size=300))
def test_arbitrary_bytes_raise_typed(data: bytes) -> None:
    _load_bytes(data)


@FUZZ
@given(st.integers(0, 2000), st.text(st.characters(blacklist_categories=("Cs",)), max_size=40))
def test_truncated_and_spliced_files(cut: int, junk: str) -> None:
    """The shipped scenario file cut at any point, with junk spliced in."""
    text = (SCENARIOS / "paper_mu1.toml").read_text()
    _load_bytes((text[:cut] + junk + text[cut:cut + 400]).encode())
