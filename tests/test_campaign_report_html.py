"""``report.html`` (issue 26): one self-contained page, read back with the standard library's
html.parser: every image a data: URI, no script, no external URL, and its tables hold the
numbers of ``report.json`` (graded claims, pass rates, Sobol indices, statuses, facts).
An opt-in check renders it with headless Chromium when that is installed."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from elsync.runtime.campaign import spec
from elsync.runtime.campaign.report import write_report

CAMP = {
    "base": "paper_mu1", "seed": 9,
    "overrides": {"output": {"t_final": 2.0}},
    "dispersions": {"limits.mu": {"dist": "uniform", "low": 1.0, "high": 100.0, "per": "run"},
                    "agents.q0": {"dist": "uniform", "low": -0.1, "high": 0.1,
                                  "mode": "offset"}},
    "criteria": {"tau_c_ratio": 2.0, "rms_sync_error": 0.5, "window": 1.0},
}


class Page(HTMLParser):
    """Tables (id -> rows of {data-key: text}), img sources, every URL-bearing attribute, tags."""

    def __init__(self) -> None:
        super().__init__()
        self.tables: dict[str, list[dict[str, str]]] = {}
        self.imgs: list[str] = []
        self.urls: list[str] = []
        self.tags: set[str] = set()
        self._table: str | None = None
        self._row: dict[str, str] | None = None
        self._cell: str | None = None

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        self.tags.add(tag)
        for k in ("src", "href", "srcset", "action", "data", "poster", "background"):
            if a.get(k) is not None:
                self.urls.append(a[k] or "")
        if tag == "img":
            self.imgs.append(a.get("src") or "")
        elif tag == "table":
            self._table = a.get("id") or f"table{len(self.tables)}"
            self.tables[self._table] = []
        elif tag == "tr" and self._table is not None:
            self._row = {}
        elif tag == "td" and self._row is not None:
            self._cell = a.get("data-key") or ""
            self._row[self._cell] = ""

    def handle_endtag(self, tag: str) -> None:
        if tag == "td":
            self._cell = None
        elif tag == "tr" and self._row is not None and self._table is not None:
            if self._row:
                self.tables[self._table].append(self._row)
            self._row = None
        elif tag == "table":
            self._table = None

    def handle_data(self, data: str) -> None:
        if self._cell is not None and self._row is not None:
            self._row[self._cell] += data


def parse(path: Path) -> Page:
    page = Page()
    page.feed(path.read_text(encoding="utf-8"))
    page.close()
    return page


def same(cell: str, value) -> bool:
    """A cell shows the JSON value (numbers to 4 significant digits)."""
    if value is None:
        return cell == "–"
    if isinstance(value, bool):
        return cell == ("yes" if value else "no")
    if isinstance(value, (int, float)):
        return math.isclose(float(cell), value, rel_tol=1e-3, abs_tol=1e-12)
    return cell == str(value)


def check_page(folder: Path) -> tuple[Page, dict]:
    """The checks every report.html must pass; returns the page and report.json."""
    doc = json.loads((folder / "report.json").read_text())
    text = (folder / "report.html").read_text(encoding="utf-8")
    page = parse(folder / "report.html")
    assert page.imgs and all(s.startswith("data:image/png;base64,") for s in page.imgs)
    assert len(page.imgs) == len(doc["figures"])
    assert all(u.startswith("data:") for u in page.urls), [u[:40] for u in page.urls]
    assert "script" not in page.tags and "link" not in page.tags and "iframe" not in page.tags
    assert "http://" not in text and "https://" not in text and "url(" not in text
    for tid, key in (("graded", "graded"), ("pass-rates", "pass_rates"),
                     ("statuses", "statuses")):
        rows = page.tables[tid]
        assert len(rows) == len(doc[key]), tid
        for cells, want in zip(rows, doc[key], strict=True):
            for k, cell in cells.items():
                assert same(cell, want[k]), (tid, k, cell, want[k])
    facts = {r["what"]: r["value"] for r in page.tables["facts"]}
    assert facts["runs stored"] == str(doc["runs"]) and facts["master seed"] == str(doc["seed"])
    assert facts["elsync version"] == doc["elsync"]["version"]
    assert facts["elsync commit"].startswith(doc["elsync"]["commit"] or "unknown")
    return page, doc


def _df(camp: spec.Campaign, n: int) -> pd.DataFrame:
    rng = np.random.default_rng(0)
    peak = 1.0 + rng.gamma(2.0, 0.4, n)
    df = pd.DataFrame({"run_id": range(n), "seed": range(n), "status": ["ok"] * n,
                       "error": [""] * n, "in.limits.mu": rng.uniform(1, 100, n),
                       "in.agents.1.q0[0]": rng.uniform(-0.1, 0.1, n),
                       "m.peak_tau_c_ratio": peak,
                       "m.max_saturated_fraction": rng.uniform(0, 0.2, n),
                       "m.max_final_error": rng.uniform(1e-4, 1e-2, n),
                       "m.max_rms_error": rng.uniform(1e-3, 1.0, n)})
    df.loc[3, "status"] = "nonfinite"
    df["pass.tau_c_ratio"] = (df["status"] == "ok") & (peak <= 2.0)
    df["pass.rms_sync_error"] = (df["status"] == "ok") & (df["m.max_rms_error"] <= 0.5)
    df["pass"] = df["pass.tau_c_ratio"] & df["pass.rms_sync_error"]
    return df


def test_report_html_is_self_contained_and_holds_the_json_numbers(tmp_path: Path) -> None:
    camp = spec.from_dict(dict(CAMP, runs=60), "html", spec.CAMPAIGNS, read_only=True)
    write_report(camp, tmp_path, _df(camp, 60))
    page, doc = check_page(tmp_path)
    assert doc["runs"] == 60 and doc["runs_ok"] == 59 and doc["seed"] == 9
    g = next(r for r in doc["graded"] if r["x"] == 2.0 and not r["synchronized"])
    assert g["passed"] == int(((_df(camp, 60)["m.peak_tau_c_ratio"] <= 2.0)
                               & (_df(camp, 60)["status"] == "ok")).sum())
    assert g["band_hi"] - g["p"] == pytest.approx(doc["dkw_halfwidth"]) or g["band_hi"] == 1.0
    assert doc["sobol"] is None and doc["rare"] is None and "sobol" not in page.tables
    assert len(doc["elsync"]["commit"] or "") in (0, 40)


def test_report_html_of_a_designed_campaign_shows_the_sobol_indices(tmp_path: Path) -> None:
    raw = dict(CAMP, analysis={"sobol": True, "n": 16})
    camp = spec.from_dict(raw, "html_sobol", spec.CAMPAIGNS, read_only=True)
    df = _df(camp, camp.runs)
    df.loc[3, "status"] = "ok"  # a Sobol design needs every run
    df["m.peak_tau_c_ratio"] = 1.0 + df["in.limits.mu"] / 50.0
    write_report(camp, tmp_path, df)
    page, doc = check_page(tmp_path)
    rows = page.tables["sobol"]
    want = [(m, i, r) for m, r in doc["sobol"]["indices"].items() for i in range(len(r["names"]))]
    assert len(rows) == len(want) > 0
    for cells, (m, i, r) in zip(rows, want, strict=True):
        assert cells["metric"] == m and cells["dispersion"] == r["names"][i]
        assert same(cells["first"], r["first"][i]) and same(cells["total"], r["total"][i])
        assert same(cells["first_lo"], r["first_ci"][i][0])
    assert any(s.startswith("data:image/png") for s in page.imgs)
    assert "sobol.png" in doc["figures"]


def test_report_html_of_a_rare_event_campaign(tmp_path: Path) -> None:
    """The rare-event estimate replayed from stored rows (a fake limit state: rows made by
    the same coroutine the driver runs, the metric a function of U)."""
    from elsync.runtime.campaign import rare

    raw = dict(CAMP, analysis={"rare": {"metric": "peak_tau_c_ratio", "threshold": 3.0,
                                        "n": 50, "p0": 0.2}})
    camp = spec.from_dict(raw, "html_rare", spec.CAMPAIGNS, read_only=True)
    dim = 4
    base = _df(camp, 1).iloc[0].to_dict()

    def evaluate(items):
        for k, level, u in items:
            peak = 1.0 + 0.5 * float(np.sum(u)) / np.sqrt(dim) + 0.5
            yield {**base, "run_id": k, "seed": k, "m.peak_tau_c_ratio": peak,
                   "pass.tau_c_ratio": peak <= 2.0, rare.LEVEL: level,
                   **{f"{rare.U}[{i}]": float(x) for i, x in enumerate(u)}}

    stored: dict[int, dict] = {}
    est = rare.drive(camp, dim, stored, evaluate)
    assert est.estimate is not None and 0 < est.estimate.p < 0.05
    df = pd.DataFrame([stored[k] for k in sorted(stored)])
    write_report(camp, tmp_path, df)
    page, doc = check_page(tmp_path)
    (cells,) = page.tables["rare"]
    for k, cell in cells.items():
        assert same(cell, doc["rare"][k]), (k, cell)
    assert doc["rare"]["p"] == est.estimate.p and doc["rare"]["runs"] == est.runs == len(df)
    assert len(page.tables["rare-levels"]) == est.estimate.levels
    assert doc["runs_summarised"] == 50  # graded claims over level 0 only
    assert "P(m.peak_tau_c_ratio &gt; 3)" in (tmp_path / "report.html").read_text()


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.skipif(CHROMIUM is None, reason="headless Chromium is not installed (opt-in: "
                    "`apt-get install chromium`; it is not in .ci/apt because the browser and "
                    "its libraries are several hundred MB, too heavy for every CI run)")
def test_report_html_renders_in_headless_chromium(tmp_path: Path) -> None:
    camp = spec.from_dict(dict(CAMP, runs=60), "html", spec.CAMPAIGNS, read_only=True)
    write_report(camp, tmp_path, _df(camp, 60))
    shot = tmp_path / "shot.png"
    assert CHROMIUM is not None
    p = subprocess.run([CHROMIUM, "--headless", "--disable-gpu", "--no-sandbox",
                        "--hide-scrollbars", "--window-size=1200,2400",
                        f"--screenshot={shot}", (tmp_path / "report.html").as_uri()],
                       capture_output=True, text=True, timeout=180, check=False)
    assert p.returncode == 0 and shot.is_file(), p.stderr[-2000:]
    import matplotlib.image as mpimg

    img = mpimg.imread(shot)
    assert img.shape[0] == 2400 and img.shape[1] == 1200
    assert np.std(img[..., :3]) > 0.05  # not a blank page: text, tables and figures drawn
