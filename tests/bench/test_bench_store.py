"""The SQLite store: one row per key, NULL for missing values, foreign files refused."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest

from mecanav.bench.episodes import BatchResult
from mecanav.bench.store import Store, StoreError, comparable, run_columns


def row(episode: int, **values) -> dict:
    base = {name: None for name, _ in run_columns()}
    base |= {
        "family": "crossing", "episode": episode, "params_hash": f"h{episode}", "method": "none",
        "perception": "kalman", "options_hash": "o", "method_hash": "m", "seed": 0,
        "params_json": "{}",
        "success": True, "collided": False, "wall_time_s": 1.5,
    }  # fmt: skip
    return base | values


def test_rows_are_stored_once_per_key(tmp_path: Path) -> None:
    with Store(tmp_path / "r.sqlite") as store:
        assert store.add(BatchResult([row(0), row(1)], [])) == 2
        assert store.add(BatchResult([row(1, wall_time_s=9.0), row(2)], [])) == 1
        assert store.count() == 3
        assert store.stored("crossing", "none", "kalman", "o", 0, "m") == {
            (0, "h0"),
            (1, "h1"),
            (2, "h2"),
        }
        assert store.stored("crossing", "none", "kalman", "o", 1, "m") == set()
        assert store.stored("crossing", "none", "kalman", "o", 0, "other settings") == set()
        rows = store.rows()
    assert rows[1]["wall_time_s"] == 1.5  # the first computation is kept
    assert rows[0]["success"] == 1 and rows[0]["collided"] == 0
    assert "wall_time_s" not in comparable(rows)[0]


def test_nan_is_stored_as_null_and_rows_survive_reopening(tmp_path: Path) -> None:
    path = tmp_path / "r.sqlite"
    with Store(path) as store:
        store.add(BatchResult([row(0, min_clearance_m=float("nan"), time_to_goal_s=12.5)], []))
        store.add_setup("o", '{"a": 1}')
        store.add_setup("o", '{"a": 2}')
    with Store(path, create=False) as store:
        (r,) = store.rows()
        assert r["min_clearance_m"] is None and r["time_to_goal_s"] == 12.5
        assert store.setups() == {"o": '{"a": 1}'}


def test_trajectories_share_the_row_key(tmp_path: Path) -> None:
    key = {k: row(0)[k] for k in ("family", "episode", "params_hash", "method", "perception",
                                  "options_hash", "method_hash", "seed")}  # fmt: skip
    with Store(tmp_path / "r.sqlite") as store:
        store.add(BatchResult([row(0)], [key | {"data": "[1]"}]))
        store.add(BatchResult([row(0)], [key | {"data": "[2]"}]))
        assert [t["data"] for t in store.trajectories()] == ["[1]"]


def test_foreign_files_are_refused(tmp_path: Path) -> None:
    text = tmp_path / "notes.sqlite"
    text.write_text("not a database, just some text " * 100)
    with pytest.raises(StoreError, match="not a benchmark store"):
        Store(text)
    other = tmp_path / "other.sqlite"
    with sqlite3.connect(other) as conn:
        conn.execute("CREATE TABLE runs (a INTEGER)")
    with pytest.raises(StoreError, match="other columns"):
        Store(other)
    with pytest.raises(StoreError, match="no such"):
        Store(tmp_path / "missing.sqlite", create=False)
