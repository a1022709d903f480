"""Campaign files (TOML, ``campaigns/*.toml``): parsing and complete validation.

A campaign is a base scenario, dispersions of its keys, integrator (or any scalar) settings to
sweep, a run count, a master seed and pass criteria. :func:`load` checks every item and raises a
typed :mod:`runtime.campaign.errors` exception naming it; nothing runs before. Dispersions are
applied to the raw scenario table and validated by :func:`runtime.scenario.from_dict`, so every
key the runtime accepts can be dispersed. Format: docs/campaigns.md.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import re
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from elsync.derive import resources

from .. import scenario as scn
from ..errors import RuntimeElsyncError
from .errors import (
    BaseScenarioError,
    CampaignError,
    CampaignNameError,
    CriteriaError,
    DispersionError,
    DistributionError,
    SweepError,
    UnknownCampaignError,
    UnknownKeyError,
)

CAMPAIGNS = resources.CAMPAIGNS  # campaigns/ of the checkout, or the packaged copy
NAME = re.compile(r"[A-Za-z0-9_-]{1,128}")  # a folder name: plain, at most 128 characters
TOP = {"name", "description", "base", "runs", "seed", "overrides", "sweep", "dispersions",
       "criteria", "stop", "analysis"}
STOP_KEYS = {"width", "criterion"}  # [stop]: sequential stopping on a headline probability
ANALYSIS_KEYS = {"sobol", "n", "rare"}  # [analysis]: a Saltelli design or a rare event
# [analysis] rare = {...}: P(metric > threshold) by subset simulation over the dispersions
RARE_KEYS = {"metric", "threshold", "p0", "n", "max_levels", "spread"}
# The network-wide metrics of every run (runtime/campaign/evaluate.py, columns m.<name>): what a
# rare-event campaign may ask P(metric > threshold) of.
AGGREGATES = ("peak_tau_c_ratio", "max_saturated_fraction", "max_final_error", "max_rms_error",
              "last_saturated_t")
RARE_MAX_N = 100_000  # samples per level
RARE_MAX_LEVELS = 30
DISTS = {"uniform": {"low", "high"}, "normal": {"mean", "std"}, "loguniform": {"low", "high"},
         "choice": {"values", "weights"}}
DISP_KEYS = {"dist", "mode", "per", "agents", "rotation"} | set().union(*DISTS.values())
MODES = ("absolute", "offset", "relative", "scale")  # v, nom + v, nom (1 + v), nom v
PERS = ("axis", "agent", "run")
CRITERIA = {"tau_c_ratio", "rms_sync_error", "window", "no_saturation_after",
            "estimates_bounded"}
MAX_RUNS = 1_000_000  # about 3 days of paper runs on 2 cores; more is a typo


@dataclass(frozen=True)
class Distribution:
    """One distribution. ``kind`` in DISTS; ``args`` its parameters (``values`` a tuple)."""

    kind: str
    args: tuple[tuple[str, Any], ...]

    def arg(self, name: str, default: Any = None) -> Any:
        """Parameter ``name`` of the distribution."""
        return dict(self.args).get(name, default)

    def central(self) -> Any:
        """A representative value (dry runs): midpoint, mean, geometric mean, first choice."""
        if self.kind == "uniform":
            return 0.5 * (self.arg("low") + self.arg("high"))
        if self.kind == "normal":
            return self.arg("mean", 0.0)
        if self.kind == "loguniform":
            return math.sqrt(self.arg("low") * self.arg("high"))
        return self.arg("values")[0]


@dataclass(frozen=True)
class Dispersion:
    """A dispersed scenario key. ``section`` is a scenario section or ``agents``; ``field`` the
    key inside it; ``agents`` the agent ids (None: all) for agent keys; ``rotation`` the standard
    deviation (rad) of the random rotation applied to a full inertia matrix."""

    key: str
    section: str
    field: str
    dist: Distribution
    mode: str
    per: str
    agents: tuple[int, ...] | None
    rotation: float


@dataclass(frozen=True)
class Criteria:
    """Pass criteria (None: not checked). tau_c_ratio k: max |tau_c| <= k tau_max over every
    accepted step; rms_sync_error eps: RMS sync error over the last ``window`` s <= eps for every
    agent; no_saturation_after T (s): no sample at t >= T with |tau_c| > tau_max; estimates_bounded:
    the runtime's bounded-estimates check."""

    tau_c_ratio: float | None = None
    rms_sync_error: float | None = None
    window: float = 10.0
    no_saturation_after: float | None = None
    estimates_bounded: bool = False

    def names(self) -> list[str]:
        """Names of the active criteria (the ``pass.<name>`` columns)."""
        out = [k for k in ("tau_c_ratio", "rms_sync_error", "no_saturation_after")
               if getattr(self, k) is not None]
        return out + (["estimates_bounded"] if self.estimates_bounded else [])


@dataclass(frozen=True)
class Rare:
    """``[analysis] rare``: P(m.<metric> > threshold) by subset simulation (runtime/campaign/
    rare.py) with ``n`` samples per level, the ``p0 n`` smallest margins seeding the next level's
    chains (component-wise Metropolis, uniform proposal of half-width ``spread`` in the standard
    normal space), at most ``max_levels`` conditional levels."""

    metric: str
    threshold: float
    p0: float = 0.1
    n: int = 100
    max_levels: int = 8
    spread: float = 1.0

    @property
    def seeds(self) -> int:
        """Chains per conditional level (p0 n)."""
        return int(round(self.p0 * self.n))

    def budget(self) -> int:
        """The most runs it can take: n, then (1/p0 - 1) p0 n per conditional level."""
        steps = -(-self.n // self.seeds)
        return self.n + self.max_levels * (steps - 1) * self.seeds


@dataclass(frozen=True)
class Campaign:
    """A validated campaign. ``base_raw`` is the base scenario table with the overrides merged
    (never mutated); ``sweep`` is ((key, values), ...) in file order; ``n`` the system's dof;
    ``base_dir`` the base scenario's folder (resolves a relative ``system``; not in the digest).
    """

    name: str
    description: str
    base: str
    base_raw: dict[str, Any]
    runs: int
    seed: int
    dispersions: tuple[Dispersion, ...]
    sweep: tuple[tuple[str, tuple[Any, ...]], ...]
    criteria: Criteria
    n: int
    base_dir: str = ""
    # [stop] (width, criterion column): stop when the 95 % Wilson interval of P(criterion) over
    # the stored runs is at most width wide (or at ``runs``). Not in the digest: it decides how
    # many runs, never what a run is.
    stop: tuple[float, str] | None = None
    # [analysis] sobol = true, n = N: the runs are a Saltelli design of N base rows over the
    # dispersions (runtime/campaign/design.py); None: independent draws.
    sobol_n: int | None = None
    # [analysis] rare = {...}: a rare-event campaign (runs: its budget, Rare.budget()); None:
    # independent draws.
    rare: Rare | None = None

    def with_runs(self, runs: int) -> Campaign:
        """The same campaign with another run count (the first runs do not change)."""
        if self.rare is not None and runs != self.runs:
            raise CampaignError(self.name, "runs", "a rare-event campaign's runs are decided by "
                                f"subset simulation (at most {self.runs}); got {runs}")
        if self.sobol_n is not None and runs != self.runs:
            raise CampaignError(self.name, "runs", f"a Sobol design of n = {self.sobol_n} has "
                                f"exactly {self.runs} runs (n (dispersions + 2)); got {runs}")
        return replace(self, runs=_runs(self.name, runs))

    def digest(self) -> str:
        """SHA-256 of everything that decides a run's inputs and verdict (not the run count)."""
        doc = {"base_raw": self.base_raw, "seed": self.seed, "sweep": self.sweep,
               "dispersions": [d.__dict__ | {"dist": d.dist.__dict__} for d in self.dispersions],
               "criteria": self.criteria.__dict__,
               **({"sobol_n": self.sobol_n} if self.sobol_n is not None else {}),
               **({"rare": self.rare.__dict__} if self.rare is not None else {})}
        return hashlib.sha256(json.dumps(doc, sort_keys=True, default=repr).encode()).hexdigest()


def known() -> list[str]:
    """Names of the shipped campaigns (file stems in ``campaigns/``)."""
    return sorted(p.stem for p in CAMPAIGNS.glob("*.toml"))


def resolve(name_or_path: str) -> Path:
    """A campaign name (``paper_mu1_dispersions``) or a path to a TOML file."""
    p = Path(name_or_path)
    if p.suffix == ".toml" and p.is_file():
        return p
    if NAME.fullmatch(name_or_path) and (CAMPAIGNS / f"{name_or_path}.toml").is_file():
        return CAMPAIGNS / f"{name_or_path}.toml"
    raise UnknownCampaignError(name_or_path, known())


def load(name_or_path: str, runs: int | None = None, read_only: bool = False) -> Campaign:
    """Read and validate a campaign file; ``runs`` overrides its run count. ``read_only``: for
    the commands that only read a results folder (status, report): the file and its base
    scenario are parsed and the digest computed, but the base scenario is not validated
    against its system (which compiles and loads the system's C): nothing is compiled or
    loaded (``n`` is then 0)."""
    path = resolve(name_or_path)
    try:
        text = path.read_bytes().decode("utf-8")
        raw = tomllib.loads(text)
    except (UnicodeDecodeError, tomllib.TOMLDecodeError, RecursionError) as exc:
        raise CampaignError(path.stem, "file", f"not valid UTF-8 TOML: {exc}") from exc
    except OSError as exc:
        raise CampaignError(path.stem, "file", f"cannot read: {exc}") from exc
    camp = from_dict(raw, path.stem, path.parent, read_only=read_only)
    return camp if runs is None else camp.with_runs(runs)


def _check_table(c: str, where: str, d: Any, allowed: set[str]) -> dict:
    if not isinstance(d, dict):
        raise CampaignError(c, where, "expected a table")
    extra = sorted(set(d) - allowed)
    if extra:
        raise UnknownKeyError(c, f"{where}.{extra[0]}" if where else extra[0],
                              f"unknown key (allowed: {', '.join(sorted(allowed))})")
    return d


def _table(c: str, where: str, d: Any) -> dict:
    if not isinstance(d, dict):
        raise CampaignError(c, where, "expected a table")
    return d


def _number(c: str, item: str, v: Any, exc: type[CampaignError] = CampaignError) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise exc(c, item, f"expected a finite number, got {v!r}")
    return float(v)


def _runs(c: str, v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= MAX_RUNS:
        raise CampaignError(c, "runs", f"an integer in [1, {MAX_RUNS}] is required, got {v!r}")
    return v


def _distribution(c: str, where: str, d: dict) -> Distribution:
    kind = d.get("dist")
    if not isinstance(kind, str) or kind not in DISTS:
        raise DistributionError(c, f"{where}.dist", f"unknown distribution {kind!r} (known: "
                                f"{', '.join(DISTS)})")
    for k in set().union(*DISTS.values()) - DISTS[kind]:
        if k in d:
            raise DistributionError(c, f"{where}.{k}", f"not a parameter of {kind!r} (its "
                                    f"parameters: {', '.join(sorted(DISTS[kind]))})")
    if kind in ("uniform", "loguniform"):
        lo = _number(c, f"{where}.low", d.get("low"), DistributionError)
        hi = _number(c, f"{where}.high", d.get("high"), DistributionError)
        if not lo < hi:
            raise DistributionError(c, f"{where}.high", f"must be > low ({lo}), got {hi}")
        if kind == "loguniform" and lo <= 0:
            raise DistributionError(c, f"{where}.low", f"loguniform needs low > 0, got {lo}")
        return Distribution(kind, (("low", lo), ("high", hi)))
    if kind == "normal":
        mean = _number(c, f"{where}.mean", d.get("mean", 0.0), DistributionError)
        std = _number(c, f"{where}.std", d.get("std"), DistributionError)
        if std <= 0:
            raise DistributionError(c, f"{where}.std", f"must be > 0, got {std}")
        return Distribution(kind, (("mean", mean), ("std", std)))
    vals = d.get("values")
    if not isinstance(vals, list) or not vals:
        raise DistributionError(c, f"{where}.values", "a non-empty list is required")
    types = {type(v) for v in vals}
    if not (types <= {int, float} or types == {str} or types == {bool}):
        raise DistributionError(c, f"{where}.values", "all numbers, all strings or all booleans")
    if types <= {int, float}:
        vals = [_number(c, f"{where}.values[{i}]", v, DistributionError)
                for i, v in enumerate(vals)]
    w = d.get("weights")
    if w is not None:
        if not isinstance(w, list) or len(w) != len(vals):
            raise DistributionError(c, f"{where}.weights", f"a list of {len(vals)} numbers")
        w = [_number(c, f"{where}.weights[{i}]", x, DistributionError) for i, x in enumerate(w)]
        if min(w) < 0 or sum(w) <= 0:
            raise DistributionError(c, f"{where}.weights", "must be >= 0 with a positive sum")
        w = tuple(x / sum(w) for x in w)
    return Distribution(kind, (("values", tuple(vals)), ("weights", w)))


def _dispersion(c: str, key: str, d: Any, agent_ids: list[int]) -> Dispersion:
    where = f"dispersions.{key}"
    _check_table(c, where, d, DISP_KEYS)
    parts = key.split(".")
    if len(parts) != 2:
        raise UnknownKeyError(c, where, "expected '<section>.<key>' or 'agents.<key>'")
    sec, fld = parts
    allowed = (scn.AGENT_KEYS - {"id"}) if sec == "agents" else scn.SECTIONS.get(sec)
    if allowed is None or fld not in allowed:
        raise UnknownKeyError(c, where, "not a scenario key (sections: "
                              f"{', '.join(sorted(scn.SECTIONS))}, agents)")
    dist = _distribution(c, where, d)
    mode = d.get("mode", "absolute")
    if mode not in MODES:
        raise DispersionError(c, f"{where}.mode", f"{mode!r}; known: {', '.join(MODES)}")
    if dist.kind == "choice" and mode != "absolute" and not isinstance(
            dist.arg("values")[0], float):
        raise DispersionError(c, f"{where}.mode", "non-numeric choices need mode 'absolute'")
    per = d.get("per", "axis")
    if per not in PERS:
        raise DispersionError(c, f"{where}.per", f"{per!r}; known: {', '.join(PERS)}")
    agents = d.get("agents")
    if agents is not None:
        if sec != "agents":
            raise DispersionError(c, f"{where}.agents", "only for agents.* keys")
        if not isinstance(agents, list) or not agents or any(
                isinstance(a, bool) or a not in agent_ids for a in agents):
            raise DispersionError(c, f"{where}.agents", f"a non-empty list of agent ids of the "
                                  f"base scenario ({agent_ids}), got {agents!r}")
        if len(set(agents)) != len(agents):
            raise DispersionError(c, f"{where}.agents", "duplicate agent id")
        agents = tuple(sorted(agents))
    rot = d.get("rotation", 0.0)
    rot = _number(c, f"{where}.rotation", rot, DispersionError)
    if rot < 0 or (rot and fld != "inertia"):
        raise DispersionError(c, f"{where}.rotation", "a std >= 0 (rad), for agents.inertia")
    return Dispersion(key, sec, fld, dist, mode, per, agents, rot)


def _criteria(c: str, d: Any) -> Criteria:
    _check_table(c, "criteria", d, CRITERIA)
    vals: dict[str, Any] = {}
    for k in ("tau_c_ratio", "rms_sync_error", "no_saturation_after", "window"):
        if k in d:
            vals[k] = _number(c, f"criteria.{k}", d[k], CriteriaError)
            if vals[k] < 0 or (k != "no_saturation_after" and vals[k] == 0):
                raise CriteriaError(c, f"criteria.{k}", f"must be > 0, got {vals[k]}")
    if "estimates_bounded" in d:
        if not isinstance(d["estimates_bounded"], bool):
            raise CriteriaError(c, "criteria.estimates_bounded", "true or false")
        vals["estimates_bounded"] = d["estimates_bounded"]
    return Criteria(**vals)


def _base(c: str, raw: dict, folder: Path) -> tuple[str, dict, str]:
    base = raw.get("base")
    if not isinstance(base, str) or not base:
        raise CampaignError(c, "base", "required: a scenario name or a .toml path")
    rel = folder / base
    target = str(rel) if base.endswith(".toml") and rel.is_file() else base
    try:
        path = scn.resolve_file(target)
        braw = scn.parse(path, path.stem)
    except RuntimeElsyncError as exc:
        raise BaseScenarioError(c, "base", str(exc)) from exc
    ov = _check_table(c, "overrides", raw.get("overrides", {}), scn.TOP)
    for k, v in ov.items():
        if isinstance(v, dict) and isinstance(braw.get(k), dict):
            braw[k] = {**braw[k], **v}
        else:
            braw[k] = v
    return base, braw, str(path.resolve().parent)


def scenario(c: str, raw: dict[str, Any], base_dir: str | None = None) -> scn.Scenario:
    """``runtime.scenario.from_dict`` of a copy of ``raw`` named ``c`` (raises its errors);
    ``base_dir`` resolves a relative ``system`` folder as for the base scenario file."""
    return scn.from_dict(copy.deepcopy(raw), c, base=Path(base_dir) if base_dir else None)


def validate(c: str, item: str, raw: dict[str, Any], base_dir: str | None) -> scn.Scenario:
    """:func:`scenario`; a scenario error becomes a BaseScenarioError naming ``item``."""
    try:
        return scenario(c, raw, base_dir)
    except RuntimeElsyncError as exc:
        raise BaseScenarioError(c, item, str(exc)) from exc
    except (TypeError, ValueError, KeyError, AttributeError) as exc:  # defensive: the loader's
        raise BaseScenarioError(c, item, f"rejected by the scenario loader: {exc!r}") from exc


def from_dict(raw: dict[str, Any], stem: str, folder: Path | None = None,
              read_only: bool = False) -> Campaign:
    """Validate a parsed campaign table (see :func:`load`); ``folder`` resolves a relative base;
    ``read_only``: no validation against the system (:func:`load`)."""
    c = str(raw.get("name", stem)) if isinstance(raw, dict) else stem
    if not NAME.fullmatch(c):
        raise CampaignNameError(c, "name", "a plain name [A-Za-z0-9_-]+ is required")
    _check_table(c, "", raw, TOP)
    desc = raw.get("description", "")
    if not isinstance(desc, str):
        raise CampaignError(c, "description", "a string is required")
    base, braw, base_dir = _base(c, raw, folder or CAMPAIGNS)
    if read_only:
        found = braw.get("agents")
        agents: list[Any] = found if isinstance(found, list) else []
        ids: list[int] = [a["id"] for a in agents if isinstance(a, dict)
                          and isinstance(a.get("id"), int)]
        n = 0
    else:
        sc0 = validate(c, "base", braw, base_dir)
        ids, n = [a.id for a in sc0.agents], sc0.system.n
    sobol_n, rare = _analysis(c, raw.get("analysis"))
    seed = raw.get("seed")
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2 ** 63:
        raise CampaignError(c, "seed", f"an integer in [0, 2^63) is required, got {seed!r}")
    disp_raw = _table(c, "dispersions", raw.get("dispersions", {}))
    disps = tuple(_dispersion(c, k, v, ids) for k, v in disp_raw.items())
    sweep_raw = _table(c, "sweep", raw.get("sweep", {}))
    sweep = []
    for key, vals in sweep_raw.items():
        sec, _, fld = key.partition(".")
        if sec not in scn.SECTIONS or fld not in scn.SECTIONS[sec]:
            raise UnknownKeyError(c, f"sweep.{key}", "not a scenario key '<section>.<key>'")
        if any(d.key == key for d in disps):
            raise SweepError(c, f"sweep.{key}", "both swept and dispersed")
        if not isinstance(vals, list) or not vals or len(vals) > 1000:
            raise SweepError(c, f"sweep.{key}", "a non-empty list of at most 1000 values")
        if len({json.dumps(v, sort_keys=True) for v in vals}) != len(vals):
            raise SweepError(c, f"sweep.{key}", "duplicate value")
        sweep.append((key, tuple(vals)))
    if rare is not None:
        if not disps:
            raise CampaignError(c, "analysis.rare", "a rare-event campaign needs dispersions "
                                "(subset simulation moves through their draws)")
        if sweep:
            raise CampaignError(c, "analysis.rare", "a rare-event campaign has no sweep (one "
                                "estimate per sweep cell: make one campaign per value)")
        if "stop" in raw:
            raise CampaignError(c, "stop", "not for a rare-event campaign (subset simulation "
                                "decides its runs)")
        if "runs" in raw:
            raise CampaignError(c, "runs", "a rare-event campaign's runs are decided by subset "
                                f"simulation (at most {rare.budget()}): leave runs out")
        runs = rare.budget()
    elif sobol_n is None:
        runs = _runs(c, raw.get("runs"))
    else:
        from .design import runs as design_runs

        if not disps:
            raise CampaignError(c, "analysis.sobol", "a Sobol design needs dispersions")
        if sweep:
            raise CampaignError(c, "analysis.sobol", "a Sobol design has no sweep (one design "
                                "per sweep cell: make one campaign per value)")
        runs = design_runs(sobol_n, len(disps))
        if "runs" in raw and raw["runs"] != runs:
            raise CampaignError(c, "runs", f"a Sobol design of n = {sobol_n} over "
                                f"{len(disps)} dispersions has {runs} runs; got {raw['runs']!r} "
                                "(or leave runs out)")
    crit = _criteria(c, raw.get("criteria", {}))
    t_final = (braw.get("output") or {}).get("t_final") if isinstance(braw.get("output"),
                                                                      dict) else None
    if isinstance(t_final, (int, float)) and not isinstance(t_final, bool) and \
            crit.window > t_final:
        raise CriteriaError(c, "criteria.window", f"{crit.window} s is longer than the run "
                            f"(t_final = {t_final} s)")
    camp = Campaign(c, desc, base, braw, runs, seed, disps, tuple(sweep), crit, n, base_dir,
                    _stop(c, raw.get("stop"), crit), sobol_n, rare)
    if not read_only:
        _dry_runs(camp)
    return camp


def _analysis(c: str, d: Any) -> tuple[int | None, Rare | None]:
    """[analysis] sobol = true with n, a power of 2 (2..2^20); or rare = {...}; or nothing."""
    if d is None:
        return None, None
    tab = _check_table(c, "analysis", d, ANALYSIS_KEYS)
    if "rare" in tab:
        if "sobol" in tab or "n" in tab:
            extra = "sobol" if "sobol" in tab else "n"
            raise CampaignError(c, f"analysis.{extra}", "a campaign is a Sobol design or a "
                                "rare-event estimate, not both (analysis.rare is given)")
        return None, _rare(c, tab["rare"])
    if tab.get("sobol") is not True:
        raise CampaignError(c, "analysis.sobol", "true is required (or analysis.rare = {...})")
    n = tab.get("n")
    from .design import check_n

    if isinstance(n, bool) or not isinstance(n, int) or not check_n(n):
        raise CampaignError(c, "analysis.n", f"a power of 2 in [2, 2^20] is required, got {n!r}")
    return n, None


def _int(c: str, item: str, v: Any, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise CampaignError(c, item, f"an integer in [{lo}, {hi}] is required, got {v!r}")
    return v


def _rare(c: str, d: Any) -> Rare:
    """[analysis] rare = {metric, threshold, p0, n, max_levels, spread}, each checked."""
    w = "analysis.rare"
    tab = _check_table(c, w, d, RARE_KEYS)
    metric = tab.get("metric")
    if metric not in AGGREGATES:
        raise CampaignError(c, f"{w}.metric", f"{metric!r}: expected one of the network-wide "
                            f"metrics {', '.join(AGGREGATES)} (P(m.<metric> > threshold))")
    if "threshold" not in tab:
        raise CampaignError(c, f"{w}.threshold", "required: the metric's failure threshold")
    thr = _number(c, f"{w}.threshold", tab["threshold"])
    n = _int(c, f"{w}.n", tab.get("n", Rare.n), 10, RARE_MAX_N)
    p0 = _number(c, f"{w}.p0", tab.get("p0", Rare.p0))
    if not 0 < p0 <= 0.5:
        raise CampaignError(c, f"{w}.p0", f"a level probability in (0, 0.5] is required, got "
                            f"{p0!r}")
    seeds = p0 * n
    if abs(seeds - round(seeds)) > 1e-9 or round(seeds) < 2:
        raise CampaignError(c, f"{w}.p0", f"p0 n must be a whole number of chains >= 2 (p0 = "
                            f"{p0!r}, n = {n}: {seeds:g})")
    levels = _int(c, f"{w}.max_levels", tab.get("max_levels", Rare.max_levels), 1,
                  RARE_MAX_LEVELS)
    spread = _number(c, f"{w}.spread", tab.get("spread", Rare.spread))
    if not 0 < spread <= 10:
        raise CampaignError(c, f"{w}.spread", f"a proposal half-width in (0, 10] is required, "
                            f"got {spread!r}")
    return Rare(metric, thr, p0, n, levels, spread)


def _stop(c: str, d: Any, crit: Criteria) -> tuple[float, str] | None:
    """[stop] width (0 < w < 1) and criterion ("pass": every criterion, or one of them)."""
    if d is None:
        return None
    tab = _check_table(c, "stop", d, STOP_KEYS)
    width = _number(c, "stop.width", tab.get("width"))
    if not 0 < width < 1:
        raise CampaignError(c, "stop.width", f"a width in (0, 1) is required, got {width!r}")
    allowed = ["pass", *crit.names()]
    name = tab.get("criterion", "pass")
    if name not in allowed:
        raise CampaignError(c, "stop.criterion", f"{name!r}: expected one of {allowed}")
    return width, "pass" if name == "pass" else f"pass.{name}"


def _support_ends(dist: Distribution) -> list[Any]:
    """The extreme values a draw of ``dist`` can take (uniform, log-uniform: its bounds;
    normal: mean +- 6 standard deviations, beyond which a draw has probability 2e-9)."""
    if dist.kind in ("uniform", "loguniform"):  # just inside: draws never reach the bounds
        lo, hi = dist.arg("low"), dist.arg("high")
        inset = 1e-9 * (hi - lo)
        return [lo + inset, hi - inset]
    if dist.kind == "normal":
        m, s = dist.arg("mean", 0.0), dist.arg("std")
        return [m - 6 * s, m + 6 * s]
    return []


def _dry_runs(camp: Campaign) -> None:
    """Every sweep value and every dispersion (at its distribution's central value) must give a
    valid scenario, so a shape or type mistake is a load error naming the key, not N failed runs.
    """
    from .dispersion import apply_one, set_key

    for key, vals in camp.sweep:
        for i, v in enumerate(vals):
            raw = copy.deepcopy(camp.base_raw)
            set_key(raw, key, v)
            try:
                validate(camp.name, f"sweep.{key}[{i}]", raw, camp.base_dir)
            except BaseScenarioError as exc:
                raise SweepError(camp.name, f"sweep.{key}[{i}]", str(exc.__cause__)) from exc
    for d in camp.dispersions:
        cases = [d]
        if d.dist.kind == "choice":  # every choice must be valid, not just the first
            cases = [replace(d, dist=Distribution("choice", (("values", (v,)), ("weights", None))))
                     for v in d.dist.arg("values")]
        else:  # the ends of the support too (a normal: mean +- 6 sigma), not only the centre
            cases += [replace(d, dist=Distribution("choice", (("values", (v,)),
                                                              ("weights", None))))
                      for v in _support_ends(d.dist)]
        for case in cases:
            raw = copy.deepcopy(camp.base_raw)
            apply_one(case, raw, None, camp.n, {}, camp.name)
            try:
                validate(camp.name, f"dispersions.{d.key}", raw, camp.base_dir)
            except BaseScenarioError as exc:
                hint = " (a scalar key: use per = 'run')" if d.per == "axis" else ""
                raise DispersionError(camp.name, f"dispersions.{d.key}",
                                      f"{exc.__cause__}{hint}") from exc
