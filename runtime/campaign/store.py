"""The results folder ``out/campaigns/<name>/``: one Parquet row per run, written as runs finish.

Layout: ``campaign.json`` (the elsync marker: tool, kind, campaign name, digest of the inputs),
``parts/part-*.parquet`` (one file per finished batch, each written to a temp name and renamed),
``results.parquet`` (compaction of the parts). The folder's lock is its sibling
``.<name>.lock`` (:mod:`derive.publish.locks`), taken before anything in the folder is read, renamed
or deleted and held while the campaign runs, so ``--fresh`` cannot replace a running campaign's
folder: it is refused, naming the process that holds it. Every row carries the campaign's
digest (``campaign_digest``); :func:`foreign_rows` counts those of another version.
A run is finished when its row is on disk: resuming skips it, so runs are never redone; reading
drops duplicates of a run id (a crash between compaction and removing the parts), so no run is
ever counted twice. Only folders carrying the marker are replaced (``fresh``); anything else is
refused with a typed error naming the path.
"""

from __future__ import annotations

import json
import os
import shutil
import uuid
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from elsync.derive.publish import checkpoint, locks

from .errors import StoreError
from .spec import Campaign

MARKER = "campaign.json"
TOOL = "elsync"
KIND = "elsync.campaign/1"
FIRST = ["run_id", "seed", "status", "error", "wall_s", "traj_xxh64"]
DIGEST = "campaign_digest"  # the column every stored row carries


def default_folder(camp: Campaign, root: Path | None = None) -> Path:
    """``<root>/<name>`` (default root ``out/campaigns``); the name is a plain name."""
    return (root or Path("out") / "campaigns") / camp.name


def read_marker(folder: Path) -> dict[str, Any] | None:
    """The marker of an elsync campaign folder, or None when the folder is not one."""
    try:
        doc = json.loads((folder / MARKER).read_text())
    except (OSError, ValueError):
        return None
    if isinstance(doc, dict) and doc.get("tool") == TOOL and doc.get("kind") == KIND:
        return doc
    return None


def order_columns(df: pd.DataFrame) -> pd.DataFrame:
    """Columns in a stable order: ids and status, sweep.*, in.*, m.*, pass.*, pass."""
    cols = list(df.columns)
    rank = {"sweep.": 1, "in.": 2, "m.": 3, "pass.": 4}

    def key(c: str) -> tuple[int, int, str]:
        if c in FIRST:
            return (0, FIRST.index(c), "")
        if c == "pass":
            return (5, 0, "")
        return (next((r for p, r in rank.items() if c.startswith(p)), 6), cols.index(c), "")

    return df[sorted(cols, key=key)]


def foreign_rows(df: pd.DataFrame, digest: str) -> int:
    """Rows of ``df`` stored by another version of the campaign (their ``campaign_digest``
    differs from ``digest``; rows written before the column existed count as this version's)."""
    if DIGEST not in df.columns or df.empty:
        return 0
    col = df[DIGEST]
    return int(((col != digest) & col.notna()).sum())


def read_table(folder: Path, known: dict[str, pa.Table] | None = None) -> pd.DataFrame:
    """Every stored row of a campaign folder, one per run id, sorted by run id. ``known``: part
    file name -> the table written to it in this process (not read back: reading a one-row
    Parquet file costs ~12 ms, 12 s for a 1000-run campaign)."""
    files = ([folder / "results.parquet"] if (folder / "results.parquet").is_file() else [])
    files += sorted((folder / "parts").glob("part-*.parquet"))
    if not files:
        return pd.DataFrame({c: [] for c in FIRST})
    known = known or {}
    tables = [known[f.name] if f.name in known else pq.read_table(f) for f in files]
    try:
        df = pa.concat_tables(tables, promote_options="default").to_pandas()
    except (pa.ArrowInvalid, pa.ArrowTypeError):  # a column typed differently across parts
        df = pd.concat([t.to_pandas() for t in tables], ignore_index=True)
    df = df.drop_duplicates("run_id", keep="first").sort_values("run_id", kind="stable")
    return order_columns(df.reset_index(drop=True))


def _clear(folder: Path) -> None:
    """Remove what a campaign wrote into ``folder`` (``--fresh``, under the folder's lock): its
    marker, parts, results, report files and the rerun trees elsync marked; any other file is
    the user's and stays."""
    from .. import publish
    from .report import FILES as REPORT_FILES

    for name in (MARKER, "results.parquet", ".results.parquet.tmp", *REPORT_FILES):
        p = folder / name
        if p.is_file() and not p.is_symlink():
            p.unlink()
    parts = folder / "parts"
    if parts.is_dir() and not parts.is_symlink():
        for p in parts.glob("*.parquet"):
            if p.is_file() and not p.is_symlink() and (p.name.startswith(("part-", ".tmp-"))):
                p.unlink()
    runs = folder / "runs"
    if runs.is_dir() and not runs.is_symlink():
        for r in runs.iterdir():
            if r.is_dir() and not r.is_symlink() and publish.is_marked(r):
                shutil.rmtree(r)


class Store:
    """An open (locked) results folder of one campaign."""

    def __init__(self, folder: Path, camp: Campaign, fresh: bool = False,
                 library: str | None = None) -> None:
        self.folder = Path(folder)
        self.camp = camp
        self.library = library  # the runtime library's cache id: regenerated C = new results
        self._written: dict[str, pa.Table] = {}  # parts written by this process (compact())
        # The lock first: nothing is read, renamed or deleted before it is held.
        self._lock = locks.exclusive(self.folder, wait=False)
        try:
            self.folder.parent.mkdir(parents=True, exist_ok=True)
            self._lock.__enter__()
        except locks.LockedError as exc:
            raise StoreError(str(self.folder), f"in use by {exc.who}: a campaign is running "
                             "there; wait for it or stop it") from None
        except OSError as exc:
            raise StoreError(str(self.folder), f"cannot lock it: {exc.strerror or exc}") from exc
        self._held = True
        try:
            self._open(fresh)
        except BaseException:
            self.close()
            raise
        for tmp in (self.folder / "parts").glob(".tmp-*"):
            tmp.unlink(missing_ok=True)
        done = read_table(self.folder)
        self._done = set(int(i) for i in done["run_id"])
        self._failed = set(int(i) for i in done.loc[done["status"] != "ok", "run_id"])
        col = camp.stop[1] if camp.stop else None
        self._headline = ({int(i): bool(v) for i, v in zip(done["run_id"], done[col],
                                                            strict=True)}
                          if col is not None and col in done.columns else {})
        if self.library is None:
            self.library = (read_marker(self.folder) or {}).get("library")
        self._write_marker()

    def _open(self, fresh: bool) -> None:
        f = self.folder
        try:
            if f.exists() and not f.is_dir():
                raise StoreError(str(f), "exists and is not a folder")
            mark = read_marker(f) if f.is_dir() else None
            if f.is_dir() and mark is None and any(f.iterdir()):
                raise StoreError(str(f), f"not an elsync campaign folder (no {MARKER}); "
                                 "refusing to write into it")
            lib_changed = self.library is not None and mark is not None and mark.get(
                "library") not in (None, self.library)
            if mark is not None and (fresh or lib_changed or
                                     mark.get("digest") != self.camp.digest()):
                if not fresh:
                    what = ("the generated library changed" if lib_changed else
                            "the file or its base scenario changed")
                    raise StoreError(str(f), f"holds results of another version of campaign "
                                     f"{mark.get('name')!r} ({what}); use --fresh to replace "
                                     "them")
                _clear(f)
            (f / "parts").mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise StoreError(str(f), f"{exc.strerror or exc}") from exc

    def _write_marker(self) -> None:
        doc = {"tool": TOOL, "kind": KIND, "name": self.camp.name,
               "digest": self.camp.digest(), "runs": self.camp.runs, "seed": self.camp.seed,
               "base": self.camp.base, "criteria": self.camp.criteria.names(),
               "library": self.library}
        tmp = self.folder / f".{MARKER}.tmp"
        tmp.write_text(json.dumps(doc, indent=2) + "\n")
        os.replace(tmp, self.folder / MARKER)

    @property
    def count(self) -> int:
        """Runs stored."""
        return len(self._done)

    @property
    def failed_count(self) -> int:
        """Runs stored whose status is not ok."""
        return len(self._failed)

    def done_ids(self) -> set[int]:
        """Run ids already stored."""
        return set(self._done)

    def append(self, rows: list[dict[str, Any]]) -> None:
        """Store finished rows now (one part file, renamed into place)."""
        rows = [{**r, DIGEST: self.camp.digest()} for r in rows if r["run_id"] not in self._done]
        if not rows:
            return
        keys = list(dict.fromkeys(k for r in rows for k in r))  # union, first-seen order
        table = pa.table({k: [r.get(k) for r in rows] for k in keys})
        name = f"part-{rows[0]['run_id']:09d}-{uuid.uuid4().hex[:8]}.parquet"
        tmp = self.folder / "parts" / f".tmp-{name}"
        try:
            # pyarrow directly, uncompressed, no statistics: a part holds a few rows and is
            # merged into results.parquet by compact(); pandas + compression cost the client
            # (on the workers' cores) about 4x more per run.
            pq.write_table(table, tmp, compression="none", write_statistics=False)
            os.replace(tmp, self.folder / "parts" / name)
            self._written[name] = table
            checkpoint.reached("campaign:stored")  # a test's stop point (lock held, rows in)
        except OSError as exc:
            tmp.unlink(missing_ok=True)
            raise StoreError(str(self.folder), f"cannot write results: {exc}") from exc
        for r in rows:
            self._done.add(int(r["run_id"]))
            if r["status"] != "ok":
                self._failed.add(int(r["run_id"]))
            if self.camp.stop is not None:
                self._headline[int(r["run_id"])] = bool(r.get(self.camp.stop[1], False))

    def headline(self) -> tuple[int, int]:
        """(passes, runs) of the stopping criterion over the runs 0..m-1, m the first run id
        not stored: a prefix of run ids, so the runs that finish first (perhaps the quick ones)
        do not bias the estimate a stopping decision reads."""
        m = 0
        while m in self._done:
            m += 1
        return sum(self._headline.get(i, False) for i in range(m)), m

    def compact(self) -> pd.DataFrame:
        """Merge the parts into results.parquet (renamed into place), then remove them."""
        parts = sorted((self.folder / "parts").glob("part-*.parquet"))
        df = read_table(self.folder, self._written)
        if parts or not (self.folder / "results.parquet").is_file():
            tmp = self.folder / ".results.parquet.tmp"
            df.to_parquet(tmp, index=False)
            os.replace(tmp, self.folder / "results.parquet")
            for p in parts:
                p.unlink(missing_ok=True)
            self._written.clear()
        return df

    def close(self) -> None:
        """Release the lock (idempotent)."""
        if getattr(self, "_held", False):
            self._held = False
            self._lock.__exit__(None, None, None)

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
