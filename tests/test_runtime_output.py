"""Own what you delete, publish whole or not at all (issue 9): hostile names, --out rules,
markers, the atomic swap, recovery of killed runs, the lock, OS errors."""

from __future__ import annotations

import copy
import errno
import json
import os
import shutil
import threading
import time
import tomllib
from pathlib import Path

import pytest

from elsync.runtime import publish
from elsync.runtime.cli import main
from elsync.runtime.errors import OutputError, ScenarioError
from elsync.runtime.output import write
from elsync.runtime.scenario import SCENARIOS, from_dict
from elsync.runtime.simulate import simulate

BASE = tomllib.loads((SCENARIOS / "paper_mu1.toml").read_text())
FILES = {publish.MARKER, "metrics.json", "trajectories.npz"}


def short_raw(t_final: float = 0.2, **top) -> dict:
    raw = copy.deepcopy(BASE)
    raw["output"]["t_final"] = t_final
    raw.update(top)
    return raw


@pytest.fixture(scope="module")
def result():
    return simulate(from_dict(short_raw(), "short"))


def write_toml(path: Path, raw: dict) -> Path:
    """A minimal TOML writer for the scenario shapes used here."""
    def val(v) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        return repr(v)

    lines = [f"{k} = {val(v)}" for k, v in raw.items() if not isinstance(v, (dict, list))
             or (isinstance(v, list) and not (v and isinstance(v[0], dict)))]
    for k, v in raw.items():
        if isinstance(v, dict):
            lines.append(f"[{k}]")
            lines += [f"{kk} = {val(vv)}" for kk, vv in v.items()]
    for a in raw.get("agents", []):
        lines.append("[[agents]]")
        lines += [f"{kk} = {val(vv)}" for kk, vv in a.items()]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("name", ["..", "", "/abs/dir", "a/b", ".", "x y", "a;b", "ü"])
def test_hostile_names_refused(name: str) -> None:
    with pytest.raises(ScenarioError) as exc:
        from_dict(short_raw(name=name), name)
    assert exc.value.item == "name"


@pytest.mark.parametrize("name", ["..", "", "/abs/dir", "."])
def test_hostile_name_in_file_touches_nothing(tmp_path: Path, monkeypatch, name: str) -> None:
    proj = tmp_path / "proj"
    proj.mkdir()
    (proj / "keep.txt").write_text("user data")
    f = write_toml(proj / "s.toml", short_raw(name=name))
    monkeypatch.chdir(proj)
    assert main(["simulate", str(f), "--quiet", "--no-figures"]) == 2
    assert sorted(p.name for p in proj.iterdir()) == ["keep.txt", "s.toml"]
    assert (proj / "keep.txt").read_text() == "user data"


def test_out_dot_and_user_folder_refused(tmp_path: Path, monkeypatch) -> None:
    user = tmp_path / "user"
    user.mkdir()
    (user / "notes.txt").write_text("mine")
    monkeypatch.chdir(user)
    assert main(["simulate", "paper_mu1", "--quiet", "--no-figures", "--out", "."]) == 2
    assert main(["simulate", "paper_mu1", "--quiet", "--no-figures", "--out", str(user)]) == 2
    assert main(["simulate", "paper_mu1", "--quiet", "--no-figures", "--out",
                 str(tmp_path)]) == 2
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "paper_mu1", "--quiet", "--no-figures", "--out", "user"]) == 2
    assert [p.name for p in user.iterdir()] == ["notes.txt"]
    with pytest.raises(OutputError, match="not written by elsync"):
        publish.check_target(tmp_path / "user")
    (tmp_path / "afile").write_text("x")
    with pytest.raises(OutputError, match="not a folder"):
        publish.check_target(tmp_path / "afile")
    os.symlink(tmp_path / "elsewhere", tmp_path / "link")
    with pytest.raises(OutputError, match="symbolic link"):
        publish.check_target(tmp_path / "link")
    with pytest.raises(OutputError, match="outside the output root"):
        publish.inside(tmp_path / "root" / ".." / "x", tmp_path / "root")


def test_write_marks_and_replaces_only_its_own(tmp_path: Path, result) -> None:
    out = tmp_path / "run"
    m = write(result, out, figures=False)
    assert FILES <= {p.name for p in out.iterdir()} and m["tool"] == publish.TOOL
    assert publish.is_marked(out)
    (out / "extra.txt").write_text("the user's: carried over, never deleted")
    (out / "notes").mkdir()
    (out / "notes" / "a.md").write_text("mine")
    write(result, out, figures=False)
    assert (out / "extra.txt").read_text().startswith("the user's") and FILES <= {
        p.name for p in out.iterdir()}
    assert (out / "notes" / "a.md").read_text() == "mine"
    # a file of the run's that the user changed is the user's now: refused, nothing replaced
    (out / "metrics.json").write_text('{"tool": "elsync.runtime", "edited": true}')
    with pytest.raises(OutputError, match="metrics.json"):
        write(result, out, figures=False)
    assert "edited" in (out / "metrics.json").read_text()
    (out / "metrics.json").unlink()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no lock file left
    empty = tmp_path / "empty"
    empty.mkdir()
    write(result, empty, figures=False)
    assert publish.is_marked(empty)
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "data.csv").write_text("1,2")
    with pytest.raises(OutputError) as exc:
        write(result, foreign, figures=False)
    assert str(foreign) in exc.value.item and (foreign / "data.csv").read_text() == "1,2"
    # a metrics.json copied from an earlier run does not make a folder elsync's
    thesis = tmp_path / "thesis"
    (thesis / "figs").mkdir(parents=True)
    (thesis / "thesis.tex").write_text("\\documentclass{article}")
    shutil.copy(out / "trajectories.npz", thesis / "trajectories.npz")
    (thesis / "metrics.json").write_text(json.dumps({"tool": publish.TOOL}))
    with pytest.raises(OutputError, match="not written by elsync"):
        write(result, thesis, figures=False)
    assert sorted(p.name for p in thesis.iterdir()) == ["figs", "metrics.json", "thesis.tex",
                                                       "trajectories.npz"]


def test_os_error_is_typed_and_keeps_old_tree(tmp_path: Path, result, monkeypatch) -> None:
    out = tmp_path / "run"
    write(result, out, figures=False)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    import numpy as np

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(np, "savez_compressed", full)
    with pytest.raises(OutputError, match="disk full"):
        write(result, out, figures=False)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_recover_restores_old_and_cleans_temps(tmp_path: Path, result) -> None:
    out = tmp_path / "run"
    write(result, out, figures=False)
    good = (out / "metrics.json").read_bytes()
    # a killed publish: old tree aside, target missing, a half-built new tree, an empty temp
    os.rename(out, tmp_path / ".run.old-abc")
    half = tmp_path / ".run.new-def"
    half.mkdir()
    (half / publish.MARKER).write_text(publish.marker_text())
    (tmp_path / ".run.new-ghi").mkdir()
    foreign = tmp_path / ".run.new-user"
    foreign.mkdir()
    (foreign / "mine.txt").write_text("not elsync's: left alone")
    with publish.locked(out):
        done = publish.recover(out)
    assert (out / "metrics.json").read_bytes() == good and len(done) == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == [".run.new-user", "run"]


def test_lock_serializes_two_writers(tmp_path: Path, result) -> None:
    out = tmp_path / "run"
    order = []

    def hold():
        with publish.locked(out):
            order.append("a-in")
            time.sleep(0.5)
            order.append("a-out")

    th = threading.Thread(target=hold)
    th.start()
    time.sleep(0.1)
    write(result, out, figures=False)
    order.append("b-done")
    th.join()
    assert order == ["a-in", "a-out", "b-done"]


def test_estimates_bounded_equals_its_definition_on_random_states() -> None:
    """runtime.metrics.bounded (estimates_bounded from column extremes) against the definition
    written directly: every estimate finite, max |est| over the last 10 % <= 1.01 x the max
    before."""
    import numpy as np

    from elsync.runtime.metrics import bounded
    from elsync.runtime.simulate import Layout

    def extremes(y: np.ndarray) -> np.ndarray:
        """Per segment [0, cut), [cut, K): column max/min of the non-NaN entries and the sum of
        x - x (what runtime.native.scan computes in C; its own test checks it against this)."""
        cut = max(1, int(0.9 * len(y)))
        out = []
        for part in (y[:cut], y[cut:]):
            nan = np.isnan(part)
            with np.errstate(invalid="ignore"):
                fin = (part - part).sum(axis=0)
            out.append([np.where(nan, -np.inf, part).max(axis=0, initial=-np.inf),
                        np.where(nan, np.inf, part).min(axis=0, initial=np.inf), fin])
        return np.array(out)

    rng = np.random.default_rng(3)
    n, est = 3, [7, 5]
    lay = Layout(n=n, ids=[1, 2], pred=[0, 1], leader=[True, False], off=[6, 19], est_len=est,
                 state_size=27)

    def definition(y: np.ndarray) -> bool:
        cut = max(1, int(0.9 * len(y)))
        for o, L in zip(lay.off, lay.est_len, strict=True):
            e = np.abs(y[:, o + 2 * n:o + 2 * n + L])
            if not np.all(np.isfinite(e)):
                return False
            if e[cut:].max(initial=0.0) > 1.01 * e[:cut].max(initial=0.0) + 1e-12:
                return False
        return True

    seen = set()
    for trial in range(400):
        K = int(rng.integers(1, 40))
        y = rng.standard_normal((K, 27)) * rng.choice([1e-3, 1.0, 1e3])
        if trial % 3 == 0:  # growth at the end of one block
            y[-1, int(rng.integers(6, 27))] *= rng.choice([1.0, 1.02, 50.0])
        if trial % 7 == 0:
            y[int(rng.integers(K)), int(rng.integers(27))] = rng.choice([np.nan, np.inf, -np.inf])
        want = definition(y)
        seen.add(want)
        assert bounded(extremes(y), lay, K) == want, trial
    assert seen == {True, False}


def test_error_norms_equal_their_definition_bit_for_bit() -> None:
    """runtime.metrics.all_errors (one gather for every agent) against the definition written
    per agent: leaders to their hedged copy x_m, followers to their predecessor, both to the
    unhedged reference; norm of the (q, qd) difference."""
    import numpy as np

    from elsync.runtime.metrics import all_errors, errors
    from elsync.runtime.scenario import load
    from elsync.runtime.simulate import simulate

    res = simulate(load("paper_mu1", {"output": {"t_final": 2.0}}))
    lay = res.layout
    got = all_errors(res)
    assert len(got) == len(lay.ids) == 6
    for k in range(len(lay.ids)):
        q, qd = res.agent_q(k)
        if lay.leader[k]:
            qm, qdm = res.hedged(k)
        else:
            qm, qdm = res.agent_q(lay.ids.index(lay.pred[k]))
        q0, qd0 = res.reference()
        sync = np.sqrt(np.sum((q - qm) ** 2, axis=1) + np.sum((qd - qdm) ** 2, axis=1))
        ref = np.sqrt(np.sum((q - q0) ** 2, axis=1) + np.sum((qd - qd0) ** 2, axis=1))
        np.testing.assert_array_equal(got[k][0], sync)
        np.testing.assert_array_equal(got[k][1], ref)
        np.testing.assert_array_equal(errors(res, k)[0], sync)
        assert sync[-1] > 0 and ref.max() > 0
