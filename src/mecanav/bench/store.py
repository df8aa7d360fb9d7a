"""The benchmark's store: one SQLite file, one row per episode, committed batch by batch.

Tables:

* ``runs``: one row per (family, episode, params_hash, method, perception, options_hash,
  method_hash, seed),
  with what the episode drew and its metrics; ``wall_time_s`` is the only column that differs
  between two computations of the same row;
* ``trajectories``: the kept example trajectories (JSON), under the same key;
* ``setups``: each options hash with its options (JSON) and the facts the report draws with
  (robot speed, sonar layout).

The database runs in WAL mode and each batch is one transaction, so a process killed at any
point leaves every committed batch intact and nothing half-written; a row that exists is
never written again (``INSERT OR IGNORE`` on the key).
"""

from __future__ import annotations

import sqlite3
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mecanav.bench.episodes import KEY_COLUMNS, BatchResult
from mecanav.metrics.episode import EPISODE_METRICS

SQL_TYPES = {"bool": "INTEGER", "int": "INTEGER", "float": "REAL", "str": "TEXT"}
KEY_TYPES = ("TEXT", "INTEGER", "TEXT", "TEXT", "TEXT", "TEXT", "TEXT", "INTEGER")
INFO_COLUMNS = (
    ("params_json", "TEXT"),
    ("sim_seed", "INTEGER"),
    ("n_obstacles", "INTEGER"),
    ("obstacle_speed_m_s", "REAL"),
    ("robot_speed_m_s", "REAL"),
    ("faster_than_robot", "INTEGER"),
    ("bearing_deg", "REAL"),
)
"""What the episode drew: all of it as JSON, and the fields the report splits by."""
WALL_COLUMNS = ("wall_time_s",)
"""Columns that depend on the machine, not on the command: left out of row equality."""
GROUP_COLUMNS = ("family", "options_hash", "method", "perception", "seed")
"""The columns of a group of rows that one command computes with one set of method settings."""
FILENAME = "results.sqlite"
"""The store's file name in a benchmark's output folder."""


def run_columns() -> tuple[tuple[str, str], ...]:
    """(name, SQL type) of every column of ``runs``, in order."""
    key = tuple(zip(KEY_COLUMNS, KEY_TYPES, strict=True))
    metrics = tuple((name, SQL_TYPES[kind]) for name, kind, _ in EPISODE_METRICS)
    return key + INFO_COLUMNS + metrics + tuple((c, "REAL") for c in WALL_COLUMNS)


def _schema() -> list[str]:
    cols = ", ".join(f"{name} {kind}" for name, kind in run_columns())
    key = ", ".join(KEY_COLUMNS)
    key_cols = ", ".join(f"{n} {t}" for n, t in zip(KEY_COLUMNS, KEY_TYPES, strict=True))
    return [
        f"CREATE TABLE IF NOT EXISTS runs ({cols}, PRIMARY KEY ({key}))",
        f"CREATE TABLE IF NOT EXISTS trajectories ({key_cols}, data TEXT, PRIMARY KEY ({key}))",
        "CREATE TABLE IF NOT EXISTS setups (options_hash TEXT PRIMARY KEY, data TEXT)",
    ]


class StoreError(ValueError):
    """The file is not a benchmark store this version can use."""


class Store:
    """A benchmark store at ``path`` (created if missing)."""

    def __init__(self, path: Path, create: bool = True) -> None:
        self.path = Path(path)
        if not create and not self.path.is_file():
            raise StoreError(f"{self.path}: no such benchmark store")
        try:
            self.conn = sqlite3.connect(self.path, timeout=30.0)
            self.conn.execute("PRAGMA journal_mode=WAL")
            self.conn.execute("PRAGMA synchronous=NORMAL")
            if create:
                with self.conn:
                    for statement in _schema():
                        self.conn.execute(statement)
            self._check_columns()
        except sqlite3.DatabaseError as exc:
            raise StoreError(f"{self.path}: not a benchmark store ({exc})") from exc

    def _check_columns(self) -> None:
        have = [r[1] for r in self.conn.execute("PRAGMA table_info(runs)")]
        want = [name for name, _ in run_columns()]
        if have != want:
            missing = sorted(set(want) - set(have)) or sorted(set(have) - set(want))
            raise StoreError(
                f"{self.path}: its runs table has other columns ({', '.join(missing[:5])}): "
                "written by another version of mecanav; use another --out folder"
            )

    def close(self) -> None:
        """Close the connection."""
        self.conn.close()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def count(self) -> int:
        """Rows stored."""
        return int(self.conn.execute("SELECT COUNT(*) FROM runs").fetchone()[0])

    def stored(
        self,
        family: str,
        method: str,
        perception: str,
        options_hash: str,
        seed: int,
        method_hash: str = "",
    ) -> set[tuple[int, str]]:
        """(episode, params_hash) of the rows stored for one family × method × tracker with
        the method's settings ``method_hash``."""
        cur = self.conn.execute(
            "SELECT episode, params_hash FROM runs WHERE family = ? AND method = ? AND "
            "perception = ? AND options_hash = ? AND method_hash = ? AND seed = ?",
            (family, method, perception, options_hash, method_hash, seed),
        )
        return {(int(e), str(h)) for e, h in cur}

    def add_setup(self, options_hash: str, data: str) -> None:
        """Record the options (and report facts) of an options hash, once."""
        with self.conn:
            self.conn.execute(
                "INSERT OR IGNORE INTO setups (options_hash, data) VALUES (?, ?)",
                (options_hash, data),
            )

    def add(self, result: BatchResult) -> int:
        """Store a batch's rows and trajectories in one transaction; the rows new to the store."""
        names = [name for name, _ in run_columns()]
        if any(row.get(c) is None for row in result.rows for c in KEY_COLUMNS):
            raise ValueError("Store.add: every row needs every key column")
        rows = [tuple(_sql(row.get(n)) for n in names) for row in result.rows]
        marks = ", ".join("?" for _ in names)
        traj_cols = (*KEY_COLUMNS, "data")
        trajs = [tuple(_sql(t[c]) for c in traj_cols) for t in result.trajectories]
        with self.conn:
            before = self.conn.total_changes
            self.conn.executemany(
                f"INSERT OR IGNORE INTO runs ({', '.join(names)}) VALUES ({marks})", rows
            )
            added = self.conn.total_changes - before
            self.conn.executemany(
                f"INSERT OR IGNORE INTO trajectories ({', '.join(traj_cols)}) "
                f"VALUES ({', '.join('?' for _ in traj_cols)})",
                trajs,
            )
        return added

    def rows(
        self, columns: Sequence[str] | None = None, latest: bool = False
    ) -> list[dict[str, Any]]:
        """Every row of ``runs`` as a dict, in key order; with ``latest``, of each family ×
        options × method × tracker × seed only the rows of the method settings stored last
        (a store resumed after a method's defaults changed holds both)."""
        names = list(columns) if columns else [name for name, _ in run_columns()]
        cur = self.conn.execute(
            f"SELECT {', '.join(names)}, {', '.join(GROUP_COLUMNS)}, method_hash FROM runs "
            f"ORDER BY {', '.join(KEY_COLUMNS)}"
        )
        n, out = len(names), []
        last = self.latest_settings() if latest else {}
        for r in cur:
            if latest and last[tuple(r[n : n + len(GROUP_COLUMNS)])] != r[-1]:
                continue
            out.append(dict(zip(names, r[:n], strict=True)))
        return out

    def latest_settings(self) -> dict[tuple, str]:
        """The method_hash written last for each group of :data:`GROUP_COLUMNS`."""
        cur = self.conn.execute(
            f"SELECT {', '.join(GROUP_COLUMNS)}, method_hash FROM runs ORDER BY rowid"
        )
        return {tuple(r[:-1]): r[-1] for r in cur}

    def trajectories(self) -> list[dict[str, Any]]:
        """Every kept trajectory with its key, in key order."""
        cols = (*KEY_COLUMNS, "data")
        cur = self.conn.execute(
            f"SELECT {', '.join(cols)} FROM trajectories ORDER BY {', '.join(KEY_COLUMNS)}"
        )
        return [dict(zip(cols, r, strict=True)) for r in cur]

    def setups(self) -> dict[str, str]:
        """Options JSON by options hash."""
        return dict(self.conn.execute("SELECT options_hash, data FROM setups"))


def _sql(value: Any) -> Any:
    """A row value as SQLite stores it: bools as 0/1, NaN as NULL, numpy scalars as Python's."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, float) and value != value:
        return None
    return value


def comparable(rows: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows without the wall-time columns: what must be equal between two computations."""
    return [{k: v for k, v in r.items() if k not in WALL_COLUMNS} for r in rows]
