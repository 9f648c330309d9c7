"""The study store: one SQLite file in the study directory.

Tables: ``plans`` and ``points`` (designs in coded and natural units),
``jobs`` (design point x condition x replicate -> run id) and ``runs`` (one
row per run id: status, failure class and reason, responses, diagnostics and
provenance).  Only the coordinator writes; WAL journaling and one transaction
per change keep the file consistent through a ``kill -9``.
"""
from __future__ import annotations

import json
import sqlite3
import time
from pathlib import Path
from typing import Any, Iterable

SCHEMA = """
CREATE TABLE IF NOT EXISTS plans (
    plan TEXT PRIMARY KEY, family TEXT NOT NULL, factors TEXT NOT NULL, info TEXT NOT NULL, created REAL);
CREATE TABLE IF NOT EXISTS points (
    plan TEXT NOT NULL, point INTEGER NOT NULL, kind TEXT NOT NULL, coded TEXT NOT NULL, natural TEXT NOT NULL,
    PRIMARY KEY (plan, point));
CREATE TABLE IF NOT EXISTS jobs (
    plan TEXT NOT NULL, point INTEGER NOT NULL, condition TEXT NOT NULL, replicate INTEGER NOT NULL,
    run_id TEXT NOT NULL, PRIMARY KEY (plan, point, condition, replicate));
CREATE INDEX IF NOT EXISTS jobs_run ON jobs (run_id);
CREATE TABLE IF NOT EXISTS runs (
    run_id TEXT PRIMARY KEY, scene TEXT NOT NULL, scene_hash TEXT NOT NULL, params TEXT NOT NULL,
    seed INTEGER NOT NULL, fidelity TEXT NOT NULL, status TEXT NOT NULL DEFAULT 'pending',
    failure_class TEXT, reason TEXT, responses TEXT, diagnostics TEXT, attempts INTEGER NOT NULL DEFAULT 0,
    wall_time_s REAL, threads INTEGER, yade_version TEXT, started REAL, finished REAL, log_tail TEXT);
CREATE TABLE IF NOT EXISTS analyses (stage TEXT PRIMARY KEY, data TEXT NOT NULL, created REAL NOT NULL);
"""

RUN_STATES = ("pending", "running", "ok", "failed")


class Store:
    """Access to ``<study_dir>/store.sqlite``."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.db = sqlite3.connect(self.path, timeout=60, isolation_level=None)
        self.db.row_factory = sqlite3.Row
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.execute("PRAGMA synchronous=NORMAL")
        self.db.executescript(SCHEMA)

    def close(self) -> None:
        self.db.close()

    def __enter__(self) -> "Store":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def transaction(self):
        """``with store.transaction():`` - one atomic change."""
        db = self.db

        class _Tx:
            def __enter__(self):
                db.execute("BEGIN IMMEDIATE")

            def __exit__(self, exc_type, *rest):
                db.execute("ROLLBACK" if exc_type else "COMMIT")
                return False

        return _Tx()

    # plans -----------------------------------------------------------------
    def plan_points(self, plan: str) -> list[dict]:
        rows = self.db.execute("SELECT * FROM points WHERE plan=? ORDER BY point", (plan,)).fetchall()
        return [{"point": r["point"], "kind": r["kind"], "coded": json.loads(r["coded"]),
                 "natural": json.loads(r["natural"])} for r in rows]

    def plans(self) -> list[dict]:
        rows = self.db.execute("SELECT * FROM plans ORDER BY created, plan").fetchall()
        return [{"plan": r["plan"], "family": r["family"], "factors": json.loads(r["factors"]),
                 "info": json.loads(r["info"])} for r in rows]

    def replace_plan(self, plan: str, family: str, factors: list[str], info: dict, points: list[dict],
                     jobs: list[tuple[int, str, int, str]], runs: list[dict]) -> None:
        """Write a plan, its points, jobs and pending runs in one transaction."""
        with self.transaction():
            created = self.db.execute("SELECT created FROM plans WHERE plan=?", (plan,)).fetchone()
            self.db.execute("DELETE FROM points WHERE plan=?", (plan,))
            self.db.execute("DELETE FROM jobs WHERE plan=?", (plan,))
            self.db.execute("INSERT OR REPLACE INTO plans VALUES (?,?,?,?,?)",
                            (plan, family, json.dumps(factors), json.dumps(info, default=str),
                             created[0] if created else time.time()))
            self.db.executemany("INSERT INTO points VALUES (?,?,?,?,?)",
                                [(plan, p["point"], p["kind"], json.dumps(p["coded"]), json.dumps(p["natural"]))
                                 for p in points])
            self.db.executemany("INSERT INTO jobs VALUES (?,?,?,?,?)", [(plan, *j) for j in jobs])
            self.db.executemany(
                "INSERT OR IGNORE INTO runs (run_id, scene, scene_hash, params, seed, fidelity) VALUES (?,?,?,?,?,?)",
                [(r["run_id"], r["scene"], r["scene_hash"], json.dumps(r["params"], sort_keys=True), r["seed"],
                  r["fidelity"]) for r in runs])

    def drop_plans_except(self, keep: list[str]) -> None:
        """Forget plans no longer in the study file (their runs stay, keyed by content).

        Plans named ``@...`` belong to a stage (verification runs), not to the study file.
        """
        marks = ",".join("?" * len(keep))
        with self.transaction():
            for table in ("plans", "points", "jobs"):
                self.db.execute(f"DELETE FROM {table} WHERE plan NOT IN ({marks}) AND plan NOT LIKE '@%'", tuple(keep))

    # analyses (results of the stages after run) ----------------------------
    def save_analysis(self, stage: str, data: dict) -> None:
        with self.transaction():
            self.db.execute("INSERT OR REPLACE INTO analyses VALUES (?,?,?)",
                            (stage, json.dumps(data, default=_jsonable), time.time()))

    def analysis(self, stage: str) -> dict | None:
        row = self.db.execute("SELECT data FROM analyses WHERE stage=?", (stage,)).fetchone()
        return json.loads(row[0]) if row else None

    # runs ------------------------------------------------------------------
    def runs_of(self, plans: Iterable[str] | None = None) -> list[dict]:
        """Runs needed by the given plans (all plans when None), each once."""
        query = "SELECT DISTINCT r.* FROM runs r JOIN jobs j ON j.run_id = r.run_id"
        args: tuple = ()
        if plans is not None:
            plans = list(plans)
            query += f" WHERE j.plan IN ({','.join('?' * len(plans))})"
            args = tuple(plans)
        return [_run_row(r) for r in self.db.execute(query + " ORDER BY r.rowid", args).fetchall()]

    def mark_running(self, run_id: str) -> None:
        with self.transaction():
            self.db.execute("UPDATE runs SET status='running', started=?, attempts=attempts+1 WHERE run_id=?",
                            (time.time(), run_id))

    def reset_stale(self) -> int:
        """Runs left 'running' by a killed coordinator go back to 'pending'."""
        with self.transaction():
            return self.db.execute("UPDATE runs SET status='pending' WHERE status='running'").rowcount

    def record(self, run_id: str, outcome: dict[str, Any]) -> None:
        diag = outcome.get("diagnostics") or {}
        with self.transaction():
            self.db.execute(
                "UPDATE runs SET status=?, failure_class=?, reason=?, responses=?, diagnostics=?, wall_time_s=?, "
                "threads=?, yade_version=?, finished=?, log_tail=? WHERE run_id=?",
                (outcome["status"], outcome.get("failure_class"), outcome.get("reason"),
                 json.dumps(outcome.get("responses") or {}), json.dumps(diag), outcome.get("wall_time_s"),
                 diag.get("threads"), diag.get("yade_version"), time.time(), outcome.get("log_tail"), run_id))

    def jobs_table(self) -> list[dict]:
        rows = self.db.execute(
            "SELECT j.plan, j.point, j.condition, j.replicate, j.run_id, p.kind, p.coded, p.natural, r.status, "
            "r.failure_class, r.reason, r.responses, r.wall_time_s, r.seed, r.attempts, r.params, r.diagnostics "
            "FROM jobs j JOIN points p ON p.plan=j.plan AND p.point=j.point JOIN runs r ON r.run_id=j.run_id "
            "JOIN plans pl ON pl.plan=j.plan ORDER BY pl.created, j.plan, j.point, j.condition, j.replicate").fetchall()
        out = []
        for r in rows:
            d = dict(r)
            for k in ("coded", "natural", "responses", "params", "diagnostics"):
                d[k] = json.loads(d[k]) if d[k] else {}
            out.append(d)
        return out

    def counts(self, every_run: bool = False) -> dict[str, int]:
        """Runs by state: of the current plans' jobs, or with ``every_run`` every run the store holds (an
        earlier pick's verification, which the next round's replaced, included: the YADE runs a study cost)."""
        query = ("SELECT status, COUNT(*) FROM runs GROUP BY status" if every_run else
                 "SELECT r.status, COUNT(DISTINCT r.run_id) FROM runs r JOIN jobs j ON j.run_id=r.run_id "
                 "GROUP BY r.status")
        rows = self.db.execute(query).fetchall()
        counts = {s: 0 for s in RUN_STATES}
        counts.update({r[0]: r[1] for r in rows})
        return counts


def _jsonable(value: Any) -> Any:
    """numpy scalars and arrays as plain JSON."""
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def _run_row(row: sqlite3.Row) -> dict:
    d = dict(row)
    for k in ("params", "responses", "diagnostics"):
        d[k] = json.loads(d[k]) if d[k] else {}
    return d
