"""What the runtime knows about a generated system: ``generated/<system>/layout.json`` (the
contract written by code generation, docs/runtime.md) plus the numeric C kernels of its library.

A scenario's ``system`` resolves only to a registered system (``derive/systems/<name>.py``, read
from ``generated/<name>/``) or to a folder holding an elsync ``layout.json``. Nothing in a system
folder is evaluated: layout.json is plain JSON whose every field is type-checked here, and every
number (M(p, q), the ideal estimates) comes from the compiled C kernels through runtime.native.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from elsync.derive.resources import derive_hint

from .build import ROOT, generated_dir
from .errors import SystemNotFoundError
from .physical import LayoutMapError, PhysicalMap
from .physical import parse as parse_physical

SCHEMA = "elsync.layout/1"
C_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,63}")
MAX_N = 64          # degrees of freedom accepted from a layout
MAX_BLOCK = 1 << 20  # reals in one estimate struct


@dataclass(frozen=True)
class Member:
    """One member of an estimate struct: ``size`` reals at ``offset`` (column-major
    ``rows`` x ``cols``); ``mask`` per structure name (Theta blocks only, entries 0/1)."""

    name: str
    offset: int
    size: int
    rows: int = 0
    cols: int = 0
    regressor: str | None = None
    mask: dict[str, tuple[int, ...]] = field(default_factory=dict)


@dataclass(frozen=True)
class SystemInfo:
    """Static description of one generated system (from its layout.json).

    Attributes:
        name: system name (C prefix). n: degrees of freedom. params: parameter names, in the
        plant's ``p`` order. q / qd: coordinate names; labels and units for figures.
        structures: estimate structures the library implements; default_structure.
        leader / follower: members of the estimate structs, in struct order.
        folder: the generated folder (sources of the C library).
        physical: the base-parameter map of a system written in physical parameters (an
        agent may give its physical values), else None.
        unproved: (structure, failing required checks) pairs from layout.json ``unproved``.
        lambda_form: the form of the K_tau gain Lambda the system is proved for (layout.json
        ``gains[lambda].form``, derive/mechanics/gain_form.py; "diagonal" when a layout has no
        form).
        gain_row: (member, size) of the library's gains then limits structs, in order (the
        runtime's gain row, layout.json ``gains`` and ``limits``).
        follower_missing / follower_reason: a leaders-only library (layout.json ``"follower":
        null``): the cross-agent regressors the follower law needs and does not have, and why
        (``follower`` is then empty and ``n_follower`` 0); empty for a full library.
    """

    name: str
    n: int
    params: tuple[str, ...]
    q: tuple[str, ...]
    qd: tuple[str, ...]
    q_labels: tuple[str, ...]
    qd_labels: tuple[str, ...]
    q_units: tuple[str, ...]
    qd_units: tuple[str, ...]
    structures: tuple[str, ...]
    default_structure: str
    leader: tuple[Member, ...]
    follower: tuple[Member, ...]
    n_leader: int
    n_follower: int
    folder: Path
    physical: PhysicalMap | None = None
    lambda_form: str = "diagonal"
    unproved: tuple[tuple[str, tuple[str, ...]], ...] = ()
    follower_missing: tuple[str, ...] = ()
    follower_reason: str = ""
    gain_row: tuple[tuple[str, int], ...] = ()  # layout.json "gains" then "limits": (name, size)

    @property
    def leaders_only(self) -> bool:
        """True for a library without a follower side: every agent must be a leader."""
        return bool(self.follower_missing)

    def unproved_checks(self, structure: str) -> tuple[str, ...]:
        """Required checks that do not hold under ``structure`` (empty: every proof holds)."""
        return dict(self.unproved).get(structure, ())

    def members(self, leader: bool) -> tuple[Member, ...]:
        """Members of the leader or follower estimate struct."""
        return self.leader if leader else self.follower

    def offsets(self, leader: bool) -> dict[str, slice]:
        """Member name -> slice inside the estimate block."""
        return {m.name: slice(m.offset, m.offset + m.size) for m in self.members(leader)}

    def mask_vector(self, leader: bool, structure: str) -> np.ndarray:
        """(L,) mask of one estimate block: 0/1 per Theta entry under ``structure``, 1 for
        every non-Theta member (K_tau, qm, qdm)."""
        out = np.ones(self.n_leader if leader else self.n_follower)
        for m in self.members(leader):
            if m.mask:
                out[m.offset:m.offset + m.size] = m.mask[structure]
        return out

    def _kernels(self) -> Any:
        from . import native

        return native.kernels(self)

    @cached_property
    def diag_inertia(self) -> bool:
        """True when M(p, q) = diag(p) (probed through the C kernel): scenarios may give the
        spacecraft's ``inertia`` key."""
        return _diag_probe(self)

    def mass_matrix(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """M(q) (n x n) at parameters p (len(params)), from the C kernel."""
        return self._kernels().mass_matrix(p, q)

    def true_estimates(self, leader: bool, p: np.ndarray, q: np.ndarray,
                       p_pred: np.ndarray | None = None, q_pred: np.ndarray | None = None
                       ) -> np.ndarray:
        """The ideal estimate block (Theta*, K_tau*; zero reference copy), from the C kernels."""
        k = self._kernels()
        if leader:
            return k.ideal_leader(p, q)
        return k.ideal_follower(p, p_pred, q, q if q_pred is None else q_pred)


def registered() -> list[str]:
    """Systems registered in ``derive/systems/`` (module names; nothing is imported)."""
    from elsync.derive import systems

    return systems.names()


# Folders the user trusts as code (a scenario may name them as its system): os.pathsep-separated
# in this variable (a config entry), extended by the command lines' --trust DIR.
TRUST_VARIABLE = "ELSYNC_TRUSTED_SYSTEMS"


def trusted() -> list[Path]:
    """The folders the user has trusted as code (:data:`TRUST_VARIABLE`), resolved."""
    return [Path(p).resolve() for p in os.environ.get(TRUST_VARIABLE, "").split(os.pathsep)
            if p]


def trust(folder: Path) -> None:
    """Trust ``folder`` as code for this process and the processes it starts (the command
    lines' ``--trust DIR``)."""
    known = [str(p) for p in trusted()]
    os.environ[TRUST_VARIABLE] = os.pathsep.join([*known, str(Path(folder).resolve())])


def resolve(system: Any, generated: Path | None = None, base: Path | None = None) -> Path:
    """The generated folder of a scenario's ``system``.

    ``generated`` (the CLI's ``--generated DIR``, the API's ``generated=``: the user names it as
    code) wins. Else a registered system name maps to ``generated/<name>``; a path (absolute, or
    relative to ``base``) must be a folder holding an elsync layout.json **that the user trusts**
    (:func:`trusted`): a scenario file is data and cannot choose C code to compile and run.
    Raises SystemNotFoundError naming what to do.
    """
    if generated is not None:
        folder = Path(generated)
        if not (folder / "layout.json").is_file():
            raise SystemNotFoundError(str(generated), no_library(folder) or "--generated: no "
                                      "elsync layout.json in this folder (derive a system into "
                                      "it first)")
        return folder
    if not isinstance(system, str) or not system:
        raise SystemNotFoundError(str(system), "expected a system name or a folder")
    known = registered()
    if system in known:
        folder = generated_dir(system)
        if not (folder / "layout.json").is_file():
            raise SystemNotFoundError(system, no_library(folder, system) or f"not generated "
                                      f"yet: run {derive_hint(system)} (or pass "
                                      "--generated DIR)")
        return folder
    if "/" in system or system.startswith("."):
        folder = Path(system) if Path(system).is_absolute() else (base or Path.cwd()) / system
        if folder.resolve() not in trusted():
            raise SystemNotFoundError(system, f"the scenario names the folder {folder}, whose C "
                                      "code would be compiled and run; a scenario file cannot "
                                      f"choose code: trust the folder with --trust {folder} "
                                      f"(or --generated {folder}), or list it in "
                                      f"{TRUST_VARIABLE}")
        if (folder / "layout.json").is_file():
            return folder
        raise SystemNotFoundError(system, no_library(folder) or "not a folder holding an "
                                  "elsync layout.json")
    raise SystemNotFoundError(system, f"not a registered system (known: {', '.join(known)}) "
                              "nor a folder holding an elsync layout.json")


def _json(path: Path) -> Any:
    try:
        if path.stat().st_size > 64 << 20:
            return None
        return json.loads(path.read_bytes().decode("utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return None


def no_library(folder: Path, system: str | None = None) -> str | None:
    """Why ``folder`` holds an elsync derivation report but no C library (plain JSON read:
    ``manifest.json`` and the ``regressors`` of ``derivation.json``); None when it is not such
    a folder. A regressor without a finite linear-in-parameters form (the 2-link arm's
    cross-agent M2M1) means no library can be generated at all; failed proofs alone can be
    overridden (recorded)."""
    man = _json(folder / "manifest.json")
    if not isinstance(man, dict) or man.get("tool") != "elsync" or man.get("library") == \
            "generated":
        return None
    der = _json(folder / "derivation.json")
    found = der.get("regressors") if isinstance(der, dict) else None
    regs: dict[str, Any] = found if isinstance(found, dict) else {}
    missing = sorted(k for k, v in regs.items() if isinstance(v, dict)
                     and v.get("exists") is False)
    report = folder / "derivation.md"
    own = {"M", "C", "G"}
    decided = [k for k in missing if regs[k].get("decided") is not False]
    if decided and not own & set(missing):
        reason = " ".join(str(regs[decided[0]].get("reason") or "").split())
        reason = reason if len(reason) <= 240 else reason[:237] + "..."
        cmd = derive_hint(system, allow_failed=True) if system else \
            "`elsync derive SYSTEM --out DIR --allow-failed-checks`"
        return (f"derived, but no C library was generated: the follower law (35) cannot be "
                f"built, the cross-agent regressor(s) {', '.join(missing)} have no finite "
                f"linear-in-parameters form ({reason}); {cmd} generates a leaders-only library "
                f"(every agent a leader; recorded; see {report} and docs/runtime.md)")
    if missing:
        reason = str(regs[missing[0]].get("reason") or "")
        reason = reason if len(reason) <= 240 else reason[:237] + "..."
        undecided = regs[missing[0]].get("decided") is False
        what = ("were not formed within the derivation's expansion budget" if undecided
                else "have no finite linear-in-parameters form")
        return (f"derived, but it has no C library and cannot have one: the regressor(s) "
                f"{', '.join(missing)} {what} ({reason}), so the laws (the follower law (35) "
                f"for the cross-agent ones) cannot be built; --allow-failed-checks does not "
                f"change that (see {report} and docs/runtime.md)")
    failed = man.get("failed_checks")
    if isinstance(failed, list) and failed:
        names = ", ".join(str(f) for f in failed[:8])
        cmd = derive_hint(system, allow_failed=True) if system else \
            "`elsync derive SYSTEM --out DIR --allow-failed-checks`"
        return (f"derived, but its required checks failed ({names}), so no C library was "
                f"generated; {cmd} generates it anyway (recorded; see {report})")
    return None


def load_system(folder: Path | str) -> SystemInfo:
    """Read and check ``folder/layout.json`` (cached on the file's bytes)."""
    path = Path(folder) / "layout.json"
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise SystemNotFoundError(str(folder), f"cannot read layout.json: {exc}") from None
    return _parse(data, str(Path(folder).resolve()))


@lru_cache(maxsize=16)
def _parse(data: bytes, folder: str) -> SystemInfo:
    try:
        lay = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise SystemNotFoundError(folder, f"layout.json is not valid JSON: {exc}") from None
    return _from_layout(lay, Path(folder))


def _bad(folder: Path, item: str, why: str) -> SystemNotFoundError:
    return SystemNotFoundError(str(folder), f"layout.json: {item}: {why}")


def _strs(folder: Path, item: str, v: Any, n: int | None) -> tuple[str, ...]:
    if not isinstance(v, list) or not all(isinstance(s, str) and len(s) < 200 for s in v) \
            or (n is not None and len(v) != n):
        raise _bad(folder, item, f"expected a list of {n if n is not None else ''} strings")
    return tuple(v)


def _int(folder: Path, item: str, v: Any, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= hi:
        raise _bad(folder, item, f"expected an integer in [0, {hi}]")
    return v


def _members(folder: Path, role: str, d: Any, structures: tuple[str, ...]
             ) -> tuple[tuple[Member, ...], int]:
    if not isinstance(d, dict) or not isinstance(d.get("members"), list):
        raise _bad(folder, role, "expected {members: [...], size: ...}")
    size = _int(folder, f"{role}.size", d.get("size"), MAX_BLOCK)
    out, pos = [], 0
    for k, m in enumerate(d["members"]):
        item = f"{role}.members[{k}]"
        if not isinstance(m, dict) or not isinstance(m.get("name"), str) \
                or C_NAME.fullmatch(m["name"]) is None:
            raise _bad(folder, item, "expected a member with a C identifier name")
        off = _int(folder, f"{item}.offset", m.get("offset"), MAX_BLOCK)
        sz = _int(folder, f"{item}.size", m.get("size"), MAX_BLOCK)
        if off != pos:
            raise _bad(folder, f"{item}.offset", f"expected {pos} (members are contiguous)")
        pos += sz
        masks: dict[str, tuple[int, ...]] = {}
        if "mask" in m:
            if not isinstance(m["mask"], dict) or set(m["mask"]) != set(structures):
                raise _bad(folder, f"{item}.mask", f"expected one mask per structure "
                           f"{list(structures)}")
            for s, v in m["mask"].items():
                if not isinstance(v, list) or len(v) != sz or any(
                        isinstance(x, bool) or x not in (0, 1) for x in v):
                    raise _bad(folder, f"{item}.mask.{s}", f"expected {sz} entries 0 or 1")
                masks[s] = tuple(int(x) for x in v)
        reg = m.get("regressor")
        out.append(Member(m["name"], off, sz, _int(folder, f"{item}.rows", m.get("rows", 0),
                                                   MAX_BLOCK),
                          _int(folder, f"{item}.cols", m.get("cols", 0), MAX_BLOCK),
                          reg if isinstance(reg, str) else None, masks))
    if pos != size:
        raise _bad(folder, f"{role}.size", f"{size} != sum of member sizes {pos}")
    return tuple(out), size


def _from_layout(lay: Any, folder: Path) -> SystemInfo:
    if not isinstance(lay, dict) or lay.get("schema") != SCHEMA:
        raise _bad(folder, "schema", f"expected {SCHEMA!r}")
    name = lay.get("system")
    if not isinstance(name, str) or C_NAME.fullmatch(name) is None:
        raise _bad(folder, "system", "expected a C identifier")
    n = _int(folder, "n", lay.get("n"), MAX_N)
    if n < 1:
        raise _bad(folder, "n", "must be >= 1")
    params = _strs(folder, "parameters", lay.get("parameters"), None)
    q = _strs(folder, "q", lay.get("q"), n)
    qd = _strs(folder, "qd", lay.get("qd"), n)
    labels: dict[str, Any] = lay["labels"] if isinstance(lay.get("labels"), dict) else {}
    units: dict[str, Any] = lay["units"] if isinstance(lay.get("units"), dict) else {}
    ql = _strs(folder, "labels.q", labels.get("q", [f"q_{k + 1}" for k in range(n)]), n)
    qdl = _strs(folder, "labels.qd", labels.get("qd", [f"qd_{k + 1}" for k in range(n)]), n)
    qu = _strs(folder, "units.q", units.get("q", [""] * n), n)
    qdu = _strs(folder, "units.qd", units.get("qd", [""] * n), n)
    structures = _strs(folder, "structures", lay.get("structures"), None)
    default = lay.get("default_structure")
    if not structures or default not in structures:
        raise _bad(folder, "default_structure", f"must be one of {list(structures)}")
    leader, nl = _members(folder, "leader", lay.get("leader"), structures)
    missing, reason = _follower_absent(folder, lay)
    follower, nf = ((), 0) if missing else _members(folder, "follower", lay.get("follower"),
                                                     structures)
    for role, mem in (("leader", leader), ("follower", follower)):
        if role == "follower" and missing:
            continue
        names = {m.name for m in mem}
        need = {"K_tau", "qm", "qdm"} if role == "leader" else {"K_tau"}
        if not need <= names:
            raise _bad(folder, role, f"missing members {sorted(need - names)}")
    try:
        physical = parse_physical(lay.get("physical_parameters"), params)
    except LayoutMapError as exc:
        raise _bad(folder, "physical_parameters", str(exc)) from None
    return SystemInfo(name, n, params, q, qd, ql, qdl, qu, qdu, structures, default, leader,
                      follower, nl, nf, folder, physical, _lambda_form(folder, lay.get("gains")),
                      _unproved(folder, lay.get("unproved", {}), structures), missing, reason,
                      _gain_row(folder, lay, n))


def _gain_row(folder: Path, lay: dict, n: int) -> tuple[tuple[str, int], ...]:
    """(name, size) of layout.json ``gains`` then ``limits`` (each size 1 or n, names the
    runtime knows how to fill: ``runtime.simulate.ROW_MEMBERS``)."""
    from .simulate import ROW_MEMBERS

    row = []
    for key in ("gains", "limits"):
        entries = lay.get(key)
        if not isinstance(entries, list) or not entries:
            raise _bad(folder, key, "expected a non-empty list of {name, size}")
        for i, e in enumerate(entries):
            ok = isinstance(e, dict) and isinstance(e.get("name"), str) and \
                isinstance(e.get("size"), int) and not isinstance(e.get("size"), bool)
            if not ok or e["size"] not in (1, n):
                raise _bad(folder, f"{key}[{i}]", f"expected {{name, size 1 or {n}}}, got {e!r}")
            if e["name"] not in ROW_MEMBERS:
                raise _bad(folder, f"{key}[{i}].name", f"{e['name']!r}: this runtime fills "
                           f"{sorted(ROW_MEMBERS)} (a newer library?)")
            row.append((e["name"], e["size"]))
    return tuple(row)


def _follower_absent(folder: Path, lay: dict) -> tuple[tuple[str, ...], str]:
    """(missing regressors, reason) of a leaders-only layout (``"follower": null`` with
    ``follower_absent``), else ((), "")."""
    absent = lay.get("follower_absent")
    if lay.get("follower") is not None:
        if absent is not None:
            raise _bad(folder, "follower_absent", "only with \"follower\": null")
        return (), ""
    if not isinstance(absent, dict):
        raise _bad(folder, "follower", "null needs follower_absent {regressors, reason}")
    regs = _strs(folder, "follower_absent.regressors", absent.get("regressors"), None)
    why = absent.get("reason")
    if not regs or not all(C_NAME.fullmatch(r) for r in regs) or not isinstance(why, str) \
            or len(why) > 4000:
        raise _bad(folder, "follower_absent", "expected {regressors: [names], reason: text}")
    return regs, " ".join(why.split())


def _unproved(folder: Path, d: Any,
              structures: tuple[str, ...]) -> tuple[tuple[str, tuple[str, ...]], ...]:
    """layout.json ``unproved``: structure -> required checks that fail under it (absent: none)."""
    if not isinstance(d, dict) or not set(d) <= set(structures):
        raise _bad(folder, "unproved", f"expected an object keyed by structures {list(structures)}")
    out = {}
    for s, names in d.items():
        if not (isinstance(names, list) and names and all(isinstance(x, str) for x in names)):
            raise _bad(folder, f"unproved.{s}", "expected a non-empty list of check names")
        out[s] = tuple(names)
    return tuple(sorted(out.items()))


def _lambda_form(folder: Path, gains: Any) -> str:
    """``form`` of the ``lambda`` entry of layout.json ``gains`` (absent: "diagonal")."""
    from elsync.derive.mechanics.gain_form import DEFAULT, FORMS

    entry = next((g for g in gains if isinstance(g, dict) and g.get("name") == "Lambda"),
                 None) if isinstance(gains, list) else None
    form = entry.get("form", DEFAULT) if entry is not None else DEFAULT
    if form not in FORMS:
        raise _bad(folder, "gains.lambda.form", f"expected one of {list(FORMS)}")
    return form


def _diag_probe(info: SystemInfo) -> bool:
    if len(info.params) != info.n:
        return False
    rng = np.random.default_rng(0)
    for _ in range(3):
        p = rng.uniform(0.5, 2.0, info.n)
        q = rng.uniform(-1.0, 1.0, info.n)
        if not np.allclose(info.mass_matrix(p, q), np.diag(p), rtol=0, atol=1e-14):
            return False
    return True


__all__ = ["Member", "SystemInfo", "load_system", "registered", "resolve", "ROOT"]
