"""Sweep rows in SQLite: one row per run, committed as it finishes, never mixed across sweeps."""

from __future__ import annotations

import json
import math
import os
import sqlite3
from pathlib import Path

from ..exceptions import ConfigError
from ..metrics import LEVELS

__all__ = ["RowStore", "METRIC_COLUMNS"]

#: metric columns of each row (besides run_id, params, seed, status, outcome, flags, error, wall_time_s)
METRIC_COLUMNS = ("drift_norm_rad", "max_abs_drift_rad", "max_error_m", "final_error_m", "excess_angle",
                  "excess_velocity", "excess_acceleration", "infeasible_steps", "limits_active_steps")  # fmt: skip
#: the float metrics of a finished run (a diverged one may hold NaN, which SQLite stores as NULL)
FLOAT_METRICS = tuple(c for c in METRIC_COLUMNS if c not in ("infeasible_steps", "limits_active_steps"))
#: columns added after ndso 0.2 (added to older files on open; their old rows hold NULL)
_ADDED = {"outcome": "TEXT", "flags": "TEXT", "limits_active_steps": "REAL"}


class RowStore:
    """``rows.sqlite`` in the sweep's folder. SQLite's journal makes each commit atomic: a crash
    or a kill leaves every committed row intact and no partial one. The ``meta`` table pins the
    folder to one sweep (its name and hash); opening it for another sweep is refused.
    """

    def __init__(self, folder: str | os.PathLike, name: str, sweep_hash: str, create: bool = True):
        self.folder = Path(folder)
        try:
            if create:
                self.folder.mkdir(parents=True, exist_ok=True)
            self.path = self.folder / "rows.sqlite"
            if not create and not self.path.exists():
                raise ConfigError(f"no sweep rows in {os.fspath(self.folder)!r} (expected rows.sqlite)")
            self.db = sqlite3.connect(self.path, timeout=30)
            self.db.execute("PRAGMA journal_mode=WAL")
            self.db.execute("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT)")
            cols = ", ".join(f"{c} REAL" for c in METRIC_COLUMNS)
            self.db.execute(
                "CREATE TABLE IF NOT EXISTS runs (run_id TEXT PRIMARY KEY, params TEXT, seed INTEGER, status TEXT, "
                f"error TEXT, wall_time_s REAL, invocation INTEGER, drift_rad TEXT, {cols}, outcome TEXT, flags TEXT)"
            )
            have = {r[1] for r in self.db.execute("PRAGMA table_info(runs)")}
            for c, kind in _ADDED.items():
                if c not in have:
                    self.db.execute(f"ALTER TABLE runs ADD COLUMN {c} {kind}")
            self.db.commit()
        except (OSError, sqlite3.Error) as exc:
            raise ConfigError(f"cannot use sweep folder {os.fspath(folder)!r}: {exc}") from exc
        meta = dict(self.db.execute("SELECT key, value FROM meta"))
        if not meta:
            if not create:
                raise ConfigError(f"{os.fspath(self.path)!r} holds no sweep")
            self.db.executemany("INSERT INTO meta VALUES (?, ?)", [("name", name), ("hash", sweep_hash)])
            self.db.commit()
        elif create and (meta.get("hash") != sweep_hash):
            raise ConfigError(
                f"{os.fspath(self.folder)!r} holds rows of another sweep ({meta.get('name')!r}, hash "
                f"{meta.get('hash')}); this sweep is {name!r} ({sweep_hash}): use another --out folder"
            )
        self.meta = dict(self.db.execute("SELECT key, value FROM meta"))

    def set_meta(self, key: str, value: str) -> None:
        """Store one meta value (committed at once)."""
        self.db.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)", (key, value))
        self.db.commit()
        self.meta[key] = value

    def done_ids(self) -> set[str]:
        """The ids of the runs already stored."""
        return {r[0] for r in self.db.execute("SELECT run_id FROM runs")}

    def next_invocation(self) -> int:
        """The number of this invocation of the sweep (1 for the first)."""
        row = self.db.execute("SELECT MAX(invocation) FROM runs").fetchone()
        return (row[0] or 0) + 1

    def add(self, row: dict, invocation: int) -> None:
        """Commit one finished run's row."""
        cols = ["run_id", "params", "seed", "status", "error", "wall_time_s", "invocation", "drift_rad",
                *METRIC_COLUMNS, "outcome", "flags"]  # fmt: skip
        vals = [row["run_id"], json.dumps(row["params"], sort_keys=True), row["seed"], row["status"], row["error"],
                row["wall_time_s"], invocation, json.dumps(row.get("drift_rad")),
                *(row.get(c) for c in METRIC_COLUMNS), row.get("outcome"), json.dumps(row.get("flags"))]  # fmt: skip
        self.db.execute(f"INSERT OR IGNORE INTO runs ({', '.join(cols)}) VALUES ({', '.join('?' * len(cols))})", vals)
        self.db.commit()

    def rows(self) -> list[dict]:
        """Every stored row, by run id."""
        cur = self.db.execute("SELECT * FROM runs ORDER BY run_id")
        names = [d[0] for d in cur.description]
        out = []
        for r in cur.fetchall():
            d = dict(zip(names, r, strict=True))
            d["params"] = json.loads(d["params"])
            d["drift_rad"] = json.loads(d["drift_rad"]) if d["drift_rad"] else None
            d["flags"] = json.loads(d["flags"]) if d.get("flags") else None
            for c in ("infeasible_steps", "limits_active_steps"):  # stored as REAL; NULL: does not apply
                if d.get(c) is not None:
                    d[c] = int(d[c])
            if d["status"] == "ok":  # SQLite stores NaN as NULL: a finished run's float metric NULL was NaN
                for c in FLOAT_METRICS:
                    if d.get(c) is None:
                        d[c] = math.nan
            if d.get("outcome") is None:  # a row of an older ndso: classify it from its numbers
                d["outcome"], d["flags"] = _classify_row(d)
            out.append(d)
        return out

    def close(self) -> None:
        """Close the database."""
        self.db.close()


def _classify_row(d: dict) -> tuple[str, list[str]]:
    from ..outcome import DIVERGED, ERROR, classify_values

    if d["status"] != "ok":
        name = DIVERGED if (d.get("error") or "").startswith("IntegrationError") else ERROR
        return name, [name]
    worst = max(d[f"excess_{lv}"] for lv in LEVELS)
    name, flags = classify_values(d["max_error_m"], worst, d["infeasible_steps"], d.get("limits_active_steps"))
    return name, list(flags)
