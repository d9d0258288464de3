"""Ratings storage: SQLite in WAL mode with full synchronous commits (SPEC section 9).

Every answer is a row committed the moment it is given; nothing is ever updated in place
but a presentation's end and a session's finish, so the answer history is the data.
Several processes may write one database at once (each in its own short transaction).
"""

import json
import sqlite3
import time
from datetime import datetime, timezone
from pathlib import Path

from clapview.errors import ClapviewError
from clapview.experiment import sheet
from clapview.experiment.protocol import Plan

APPLICATION_ID = 0x436C6170  # "Clap"
SCHEMA_VERSION = 1
SCHEMA = """
CREATE TABLE IF NOT EXISTS sessions (
    id INTEGER PRIMARY KEY,
    participant TEXT NOT NULL,
    protocol TEXT NOT NULL,
    experiment INTEGER NOT NULL,
    protocol_source TEXT NOT NULL,
    seed INTEGER NOT NULL,
    plan TEXT NOT NULL,
    simulated INTEGER NOT NULL,
    started_at TEXT NOT NULL,
    finished_at TEXT
);
CREATE TABLE IF NOT EXISTS presentations (
    id INTEGER PRIMARY KEY,
    session_id INTEGER NOT NULL REFERENCES sessions(id),
    trial INTEGER NOT NULL,          -- a trial index, or -1 for the 2x2 revision phase
    started_at TEXT NOT NULL,
    finished_at TEXT,
    interrupted INTEGER NOT NULL DEFAULT 0,
    frames INTEGER,
    missed_refreshes INTEGER,
    interval_sd_ms REAL
);
CREATE TABLE IF NOT EXISTS answers (
    id INTEGER PRIMARY KEY,
    session_id INTEGER NOT NULL REFERENCES sessions(id),
    trial INTEGER NOT NULL,
    phase TEXT NOT NULL CHECK (phase IN ('single', 'revised')),
    item INTEGER NOT NULL CHECK (item BETWEEN 1 AND 19),
    score INTEGER NOT NULL CHECK (score BETWEEN -2 AND 2),
    answered_at TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS sheets (
    session_id INTEGER NOT NULL REFERENCES sessions(id),
    trial INTEGER NOT NULL,
    phase TEXT NOT NULL,
    completed_at TEXT NOT NULL,
    PRIMARY KEY (session_id, trial, phase)
);
"""
REVISION_TRIAL = -1


def now():
    return datetime.now(timezone.utc).isoformat(timespec="microseconds")


class Database:
    """A clapview ratings database; created when the file does not exist yet."""

    def __init__(self, path):
        self.path = Path(path)
        exists = self.path.exists()
        if exists and not self.path.is_file():
            raise ClapviewError(f"{path} is not a file")
        try:
            self.connection = sqlite3.connect(self.path, timeout=30, isolation_level=None)
            self.connection.execute("PRAGMA busy_timeout = 30000")
            application = self.connection.execute("PRAGMA application_id").fetchone()[0]
        except sqlite3.DatabaseError as error:
            raise ClapviewError(f"{path} is not a clapview database ({error})") from None
        if application != APPLICATION_ID and (application != 0 or self.connection.execute(
                "SELECT COUNT(*) FROM sqlite_master").fetchone()[0]):
            # another application's file (a file being made by another clapview process
            # at this moment has no tables yet: it is joined below)
            self.connection.close()
            raise ClapviewError(f"{path} is not a clapview database (another application's "
                                "SQLite file); nothing was changed")
        try:
            self._switch_to_wal()
            self.connection.execute("PRAGMA synchronous = FULL")
            self.connection.execute("PRAGMA foreign_keys = ON")
            if application != APPLICATION_ID:  # new: made in one transaction (and another
                # process making it at the same moment waits, then finds it made)
                self.connection.executescript(
                    "BEGIN IMMEDIATE;" + SCHEMA
                    + f"PRAGMA application_id = {APPLICATION_ID};"
                    + f"PRAGMA user_version = {SCHEMA_VERSION}; COMMIT;")
            else:
                with self.transaction():  # a read-only file or folder fails here, early
                    self.connection.execute("CREATE TEMP TABLE IF NOT EXISTS probe (x)")
                    self.connection.execute("UPDATE sessions SET id = id WHERE 0")
        except sqlite3.OperationalError as error:
            self.connection.close()
            raise ClapviewError(f"cannot write the database {path}: {error}") from None

    WAL_SWITCH_WAIT_S = 30.0

    def _switch_to_wal(self):
        """PRAGMA journal_mode = WAL, waiting while another process holds the file: the
        switch needs the file to itself and SQLite does not wait for that (busy_timeout
        does not apply), so two sessions opening a new database at once would otherwise
        fail with "database is locked"."""
        deadline = time.monotonic() + self.WAL_SWITCH_WAIT_S
        while True:
            try:
                self.connection.execute("PRAGMA journal_mode = WAL")
                return
            except sqlite3.OperationalError as error:
                if "locked" not in str(error) or time.monotonic() > deadline:
                    raise
                time.sleep(0.02)

    class _Transaction:
        def __init__(self, connection):
            self.connection = connection

        def __enter__(self):
            if not self.connection.in_transaction:
                self.connection.execute("BEGIN IMMEDIATE")
                self.owner = True
            else:
                self.owner = False
            return self.connection

        def __exit__(self, kind, value, traceback):
            if not self.owner:
                return
            if kind is None:
                self.connection.execute("COMMIT")
            elif self.connection.in_transaction:
                self.connection.execute("ROLLBACK")

    def transaction(self):
        """BEGIN IMMEDIATE ... COMMIT: durable on return (WAL, synchronous = FULL)."""
        return self._Transaction(self.connection)

    def close(self):
        self.connection.close()

    # sessions
    def sessions_of(self, participant, protocol_name):
        return self.connection.execute(
            "SELECT id, finished_at FROM sessions WHERE participant = ? AND protocol = ? "
            "ORDER BY id", (participant, protocol_name)).fetchall()

    def new_session(self, participant, protocol, seed, plan, simulated):
        with self.transaction() as db:
            cursor = db.execute(
                "INSERT INTO sessions (participant, protocol, experiment, protocol_source, "
                "seed, plan, simulated, started_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                (participant, protocol.name, protocol.experiment, protocol.source, seed,
                 json.dumps(plan.to_json()), int(simulated), now()))
            return cursor.lastrowid

    def session(self, session_id):
        row = self.connection.execute(
            "SELECT participant, protocol, experiment, seed, plan, simulated, finished_at "
            "FROM sessions WHERE id = ?", (session_id,)).fetchone()
        participant, protocol, experiment, seed, plan, simulated, finished = row
        return {"participant": participant, "protocol": protocol, "experiment": experiment,
                "seed": seed, "plan": Plan.from_json(json.loads(plan)),
                "simulated": bool(simulated), "finished": finished is not None}

    def finish_session(self, session_id):
        with self.transaction() as db:
            db.execute("UPDATE sessions SET finished_at = ? WHERE id = ?", (now(), session_id))

    # presentations
    def start_presentation(self, session_id, trial):
        """Record a presentation's start; an earlier one of the same trial left without an
        end was interrupted (the process died), and is marked so."""
        with self.transaction() as db:
            db.execute("UPDATE presentations SET interrupted = 1 WHERE session_id = ? AND "
                       "trial = ? AND finished_at IS NULL", (session_id, trial))
            return db.execute("INSERT INTO presentations (session_id, trial, started_at) "
                              "VALUES (?, ?, ?)", (session_id, trial, now())).lastrowid

    def finish_presentation(self, presentation_id, frames, missed, interval_sd_ms):
        with self.transaction() as db:
            db.execute("UPDATE presentations SET finished_at = ?, frames = ?, "
                       "missed_refreshes = ?, interval_sd_ms = ? WHERE id = ?",
                       (now(), frames, missed, interval_sd_ms, presentation_id))

    def presented(self, session_id, trial):
        return self.connection.execute(
            "SELECT 1 FROM presentations WHERE session_id = ? AND trial = ? AND finished_at "
            "IS NOT NULL", (session_id, trial)).fetchone() is not None

    # answers and sheets
    def answer(self, session_id, trial, phase, item, score):
        """One answer, durable when this returns."""
        if item not in sheet.ITEM_NUMBERS or score not in sheet.SCORES:
            raise ClapviewError(f"an answer is an item 1-19 and a score -2..2, got {item}, {score}")
        with self.transaction() as db:
            db.execute("INSERT INTO answers (session_id, trial, phase, item, score, answered_at)"
                       " VALUES (?, ?, ?, ?, ?, ?)", (session_id, trial, phase, item, score, now()))

    def answers(self, session_id, trial, phase):
        """The latest answer per item: {item: score}."""
        rows = self.connection.execute(
            "SELECT item, score FROM answers WHERE session_id = ? AND trial = ? AND phase = ? "
            "ORDER BY id", (session_id, trial, phase)).fetchall()
        return dict(rows)

    def complete_sheet(self, session_id, trial, phase):
        with self.transaction() as db:
            db.execute("INSERT OR IGNORE INTO sheets VALUES (?, ?, ?, ?)",
                       (session_id, trial, phase, now()))

    def sheet_completed(self, session_id, trial, phase):
        return self.connection.execute(
            "SELECT 1 FROM sheets WHERE session_id = ? AND trial = ? AND phase = ?",
            (session_id, trial, phase)).fetchone() is not None

    def simulated_sessions(self):
        return self.connection.execute(
            "SELECT COUNT(*) FROM sessions WHERE simulated = 1").fetchone()[0]

    def tidy_rows(self, include_simulated=False):
        """SPEC section 11's tidy table: the final single sheets, and for experiment 2 the
        revised ones (an item not revised keeps its first answer). Simulated participants'
        sessions are left out unless asked for: demos never mix with real data."""
        rows = []
        sessions = self.connection.execute(
            "SELECT id, participant, experiment, plan FROM sessions WHERE simulated = 0 OR ? "
            "ORDER BY id", (int(include_simulated),)).fetchall()
        for session_id, participant, experiment, plan_text in sessions:
            plan = Plan.from_json(json.loads(plan_text))
            for trial in plan.trials:
                if not self.sheet_completed(session_id, trial.index, "single"):
                    continue
                first = self.answers(session_id, trial.index, "single")
                rows += [(participant, experiment, trial.magnitude, trial.condition, "single",
                          item, first[item]) for item in sheet.ITEM_NUMBERS]
                if plan.quad and self.sheet_completed(session_id, REVISION_TRIAL, "revised"):
                    revised = self.answers(session_id, trial.index, "revised")
                    rows += [(participant, experiment, trial.magnitude, trial.condition,
                              "revised", item, revised.get(item, first[item]))
                             for item in sheet.ITEM_NUMBERS]
        return rows
