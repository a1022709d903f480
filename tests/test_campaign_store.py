"""runtime.campaign.store: parts written as rows finish, read back as one table."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from elsync.runtime.campaign import spec
from elsync.runtime.campaign.store import DIGEST, Store, read_table


def _camp() -> spec.Campaign:
    return spec.load("paper_mu1_dispersions", 4)


def test_a_part_with_ok_and_failed_rows_reads_back_as_the_union_of_columns(tmp_path: Path) -> None:
    ok = {"run_id": 0, "seed": 11, "status": "ok", "error": "", "wall_s": 0.25,
          "traj_xxh64": "ab" * 8, "in.q0": 0.125, "m.max_rms_error": 1e-3, "pass": True,
          "m.agent.1.role": "leader"}
    bad = {"run_id": 1, "seed": 12, "status": "invalid", "error": "J not positive definite",
           "wall_s": 0.01, "in.q0": -0.5, "pass": False}
    with Store(tmp_path / "c", _camp()) as st:
        st.append([ok, bad])
        st.append([dict(ok, run_id=2, seed=13)])
        st.append([dict(ok, run_id=0)])  # already stored: ignored, never duplicated
        assert st.count == 3 and st.failed_count == 1
    df = read_table(tmp_path / "c")
    assert list(df.run_id) == [0, 1, 2]
    assert set(ok) | set(bad) | {DIGEST} == set(df.columns)
    assert set(df[DIGEST]) == {_camp().digest()}  # every row carries its version
    row0, row1 = df.iloc[0], df.iloc[1]
    assert row0["m.max_rms_error"] == 1e-3 and row0["traj_xxh64"] == "ab" * 8
    assert bool(row0["pass"]) is True and bool(row1["pass"]) is False
    assert math.isnan(row1["m.max_rms_error"]) and pd.isna(row1["traj_xxh64"])
    assert row1["error"] == "J not positive definite" and row0["m.agent.1.role"] == "leader"
    assert df["seed"].dtype == "int64" and df["in.q0"].dtype == "float64"
    # compaction keeps the same table and removes the parts
    with Store(tmp_path / "c", _camp()) as st:
        merged = st.compact()
    pd.testing.assert_frame_equal(merged, df)
    assert not list((tmp_path / "c" / "parts").glob("part-*.parquet"))
    pd.testing.assert_frame_equal(read_table(tmp_path / "c"), df)
