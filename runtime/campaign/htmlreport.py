"""``report.html`` of a campaign: one self-contained page of its headline answers.

Rendered from the same dictionary as ``report.json`` (runtime/campaign/report.py ``summary``):
the facts (runs, seeds, digest, elsync version and commit), the graded claims P(peak |tau_c| <=
x tau_max) with their Wilson intervals and DKW bands, the pass rates, the CDF figure with its DKW
band, the Sobol indices and the rare-event estimate when the campaign has them, the statuses.
Figures are inlined as base64 PNG ``data:`` URIs; no script, no stylesheet, font or image from
elsewhere, no link out: the file can be mailed or archived alone. Every number cell carries its
column's key (``data-key``), so the tables can be read back and checked against the JSON.
"""

from __future__ import annotations

import base64
import math
from html import escape
from pathlib import Path
from typing import Any

STYLE = """
body { font-family: sans-serif; max-width: 72em; margin: 1.5em auto; padding: 0 1em;
       color: #111; line-height: 1.4; }
table { border-collapse: collapse; margin: 0.6em 0 1.2em; font-size: 0.9em; }
th, td { border: 1px solid #bbb; padding: 0.2em 0.5em; text-align: left; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
th { background: #eee; }
caption { text-align: left; font-weight: bold; padding: 0.2em 0; }
img { max-width: 100%; border: 1px solid #ddd; }
.answer { font-size: 1.15em; background: #f4f8ff; border-left: 4px solid #36c;
          padding: 0.4em 0.8em; }
.note { color: #555; font-size: 0.9em; }
"""


def fmt(v: Any) -> str:
    """A cell's text: integers as they are, floats to 4 significant digits, None as '–'."""
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return f"{v:.4g}" if math.isfinite(v) else str(v)
    return str(v)


def table(tid: str, caption: str, cols: list[tuple[str, str]], rows: list[dict]) -> str:
    """A table of ``rows`` (dicts) with columns (key, heading); numbers right-aligned."""
    head = "".join(f'<th data-key="{escape(k)}">{escape(h)}</th>' for k, h in cols)
    body = []
    for r in rows:
        cells = []
        for k, _ in cols:
            v = r.get(k)
            num = isinstance(v, (int, float)) and not isinstance(v, bool)
            cls = ' class="num"' if num else ""
            cells.append(f'<td data-key="{escape(k)}"{cls}>{escape(fmt(v))}</td>')
        body.append("<tr>" + "".join(cells) + "</tr>")
    return (f'<table id="{escape(tid)}"><caption>{escape(caption)}</caption>'
            f"<thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>")


def image(path: Path, alt: str) -> str:
    """``path`` (a PNG) inlined as a data: URI."""
    data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
    return f'<figure><img alt="{escape(alt)}" src="data:image/png;base64,{data}"></figure>'


def facts_rows(doc: dict) -> list[dict]:
    ev = doc["elsync"]
    commit = ev.get("commit") or "unknown (not a git checkout)"
    if ev.get("dirty"):
        commit += " (with uncommitted changes)"
    return [{"what": k, "value": v} for k, v in (
        ("campaign", doc["campaign"]), ("kind", doc["kind"]), ("base scenario", doc["base"]),
        ("runs stored", doc["runs"]), ("runs completed (status ok)", doc["runs_ok"]),
        ("runs summarised below", doc["runs_summarised"]),
        ("master seed", doc["seed"]), ("run seeds", doc["run_seeds"]),
        ("campaign digest", doc["digest"]), ("runtime library", doc.get("library") or "–"),
        ("elsync version", ev["version"]), ("elsync commit", commit))]


def render(doc: dict, folder: Path) -> str:
    """The page of the summary ``doc``; figures (``doc['figures']``) read from ``folder``."""
    name = escape(doc["campaign"])
    figs = set(doc.get("figures", []))
    out = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
           f"<title>Campaign {name}</title><style>{STYLE}</style></head><body>",
           f"<h1>Campaign <code>{name}</code></h1>"]
    if doc.get("description"):
        out.append(f"<p>{escape(doc['description'])}</p>")
    rare = doc.get("rare")
    if rare is not None:
        what = f'P(m.{escape(rare["metric"])} &gt; {escape(fmt(rare["threshold"]))})'
        if rare.get("reached"):
            said = (f'{what} = <b>{escape(fmt(rare["p"]))}</b>, coefficient of variation '
                    f'{escape(fmt(rare["cov"]))}, {rare["runs"]} runs, {rare["levels"]} levels '
                    "(subset simulation)")
        elif rare.get("p_below_about") is not None:
            said = (f'{what}: not reached in {rare["max_levels"]} levels ({rare["runs"]} runs): '
                    f'below about {escape(fmt(rare["p_below_about"]))} if the chains explored '
                    "the space (not a proven bound)")
        else:
            said = f'{what}: not available ({escape(rare.get("error", ""))})'
        out.append(f'<p class="answer" id="rare-answer">{said}</p>')
    out.append(table("facts", "Facts", [("what", "what"), ("value", "value")],
                     facts_rows(doc)))
    if doc.get("note"):
        out.append(f'<p class="note">{escape(doc["note"])}</p>')
    out.append("<h2>Graded claims: how likely is “nearly”</h2>")
    out.append('<p class="note">P(peak |τ_c| ≤ x τ_max) per group, alone and with '
               "synchronization; a run that did not complete counts as not passing. The Wilson "
               "interval is pointwise; the Dvoretzky–Kiefer–Wolfowitz band holds for every x at "
               f"once (half-width {escape(fmt(doc['dkw_halfwidth']))} over all runs).</p>")
    out.append(table("graded", "Graded claims (95 %)", [
        ("group", "group"), ("claim", "claim"), ("passed", "passed"), ("runs", "runs"),
        ("p", "P"), ("lo", "Wilson low"), ("hi", "Wilson high"), ("band_lo", "DKW low"),
        ("band_hi", "DKW high")], doc["graded"]))
    if "cdf.png" in figs:
        out.append("<h2>Empirical CDFs with the 95 % DKW band</h2>")
        out.append(image(folder / "cdf.png", "empirical CDFs with the DKW band"))
    out.append("<h2>Pass rates</h2>")
    out.append(table("pass-rates", "Pass rates (95 % Wilson intervals)", [
        ("group", "group"), ("criterion", "criterion"), ("passed", "passed"),
        ("runs", "runs"), ("rate", "rate"), ("lo", "low"), ("hi", "high")],
        doc["pass_rates"]))
    if rare is not None:
        out.append("<h2>Rare event (subset simulation)</h2>")
        out.append(table("rare", "Estimate", [
            ("metric", "metric"), ("threshold", "threshold"), ("reached", "reached"),
            ("p", "P"), ("cov", "coefficient of variation"), ("runs", "runs"),
            ("levels", "levels"), ("p_below_about", "not reached: p0^levels"),
            ("n", "samples per level"), ("p0", "p0")], [rare]))
        if rare.get("error"):
            out.append(f'<p class="note">{escape(rare["error"])}</p>')
        out.append('<p class="note">The coefficient of variation is Au and Beck\'s, chain '
                   "correlation neglected: a lower bound.</p>")
        out.append(table("rare-levels", "Levels", [
            ("level", "level"), ("metric_level", "metric level"), ("runs", "runs")],
            rare.get("level_rows", [])))
    sobol = doc.get("sobol")
    if sobol is not None:
        out.append("<h2>Sobol indices</h2>")
        rows = [{"metric": m, "dispersion": nm, "first": r["first"][i],
                 "first_lo": r["first_ci"][i][0], "first_hi": r["first_ci"][i][1],
                 "total": r["total"][i], "total_lo": r["total_ci"][i][0],
                 "total_hi": r["total_ci"][i][1]}
                for m, r in sobol.get("indices", {}).items() for i, nm in enumerate(r["names"])]
        if rows:
            out.append(table("sobol", "First-order and total indices (95 % bootstrap)", [
                ("metric", "metric"), ("dispersion", "dispersion"), ("first", "S_i"),
                ("first_lo", "low"), ("first_hi", "high"), ("total", "S_Ti"),
                ("total_lo", "low"), ("total_hi", "high")], rows))
        else:
            out.append(f'<p class="note">not available: {escape(sobol.get("why", ""))}</p>')
        if "sobol.png" in figs:
            out.append(image(folder / "sobol.png", "Sobol indices"))
    out.append("<h2>Statuses</h2>")
    out.append(table("statuses", "Run statuses", [("status", "status"), ("runs", "runs")],
                     doc["statuses"]))
    for f, alt in (("histograms.png", "histograms"), ("pass_rates.png", "pass rates"),
                   ("scatter.png", "metrics against the most influential inputs")):
        if f in figs:
            out.append(f"<h2>{escape(alt.capitalize())}</h2>")
            out.append(image(folder / f, alt))
    out.append("</body></html>")
    return "\n".join(out) + "\n"
