"""Ratings storage: SQLite in WAL mode with full synchronous commits (SPEC section 9).

Every answer is a row committed the moment it is given; nothing is ever updated in place
but a presentation's end, a run's end and a session's finish, so the answer history is the
data. Several processes may write one database at once (each in its own short transaction).
Reading (export, analysis) opens the file read-only and never needs write access.
"""

import errno
import json
import os
import shutil
import socket
import sqlite3
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

from clapview import files
from clapview.errors import ClapviewError
from clapview.experiment import sheet
from clapview.experiment.protocol import Plan

APPLICATION_ID = 0x436C6170  # "Clap"
SCHEMA_VERSION = 2
SQLITE_MAGIC = b"SQLite format 3\x00"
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
# each step from schema N-1 to N, run in the transaction that opens an older database
# (a new one is made as schema 1, then brought up the same way)
MIGRATIONS = {2: (
    # each time a session is run or resumed: every option that shaped what was shown
    # (speed, window, refresh, language, ...) and where it ran
    """CREATE TABLE runs (
    id INTEGER PRIMARY KEY,
    session_id INTEGER NOT NULL REFERENCES sessions(id),
    started_at TEXT NOT NULL,
    ended_at TEXT,
    options TEXT NOT NULL,
    ended_how TEXT,                  -- finished, stopped, taken over, display lost, ...
    host TEXT NOT NULL,
    pid INTEGER NOT NULL,
    process_started TEXT             -- the process's start (a pid used again is not it)
)""",
    # each presentation's frame log
    "ALTER TABLE presentations ADD COLUMN frame_log TEXT",
)}
REVISION_TRIAL = -1


def now():
    return datetime.now(timezone.utc).isoformat(timespec="microseconds")


def _migrations(version):
    """The statements that bring a database of schema `version` to SCHEMA_VERSION."""
    return [statement for v in range(version + 1, SCHEMA_VERSION + 1)
            for statement in MIGRATIONS[v]]


def database_files(path):
    """The database and the files SQLite keeps beside it: what no output may replace."""
    path = Path(path)
    return [path, path.with_name(path.name + "-wal"), path.with_name(path.name + "-shm")]


def _check_header(path):
    """Refuse, without opening it, a file that is not an SQLite database (a 0-byte file
    included: SQLite would take it for a new database and write one into it)."""
    try:
        with open(path, "rb") as stream:
            header = stream.read(len(SQLITE_MAGIC))
    except OSError as error:
        raise ClapviewError(f"cannot read {path}: {error.strerror}") from None
    if header != SQLITE_MAGIC:
        what = "an empty file" if not header else "not an SQLite file"
        raise ClapviewError(f"{path} is not a clapview database ({what}); nothing was changed")


def check_writable(path):
    """Refuse, before anything is made, a database path a session cannot write: no name,
    a folder, another kind of file, or a folder that is missing or cannot be written
    (SQLite keeps its journal beside the file). An empty file is taken for a new database."""
    if not str(path).strip():
        raise ClapviewError("--data is empty: name the database file")
    path = Path(path)
    if path.is_dir():
        raise ClapviewError(f"--data {path} is a folder: name the database file in it")
    if path.exists() and not path.is_file():
        raise ClapviewError(f"--data {path} is not a regular file")
    folder = path.parent
    if not folder.is_dir():
        raise ClapviewError(f"cannot make the database {path}: the folder {folder} does "
                            "not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ClapviewError(f"cannot write the database {path}: its folder {folder} "
                            "cannot be written (SQLite keeps its journal there)")
    if path.exists() and path.stat().st_size:
        # another application's file, or a newer schema: refused before anything opens (a
        # file another clapview is making at this moment has no tables yet: it passes)
        ReadOnlyDatabase(path, being_made=True).close()
    return path


class _Reader:
    """The queries of a ratings database, on a connection made by a subclass."""

    connection = None

    def _check_application(self, path, being_made=False):
        application = self.connection.execute("PRAGMA application_id").fetchone()[0]
        version = self.connection.execute("PRAGMA user_version").fetchone()[0]
        if being_made and application == 0 and not self.connection.execute(
                "SELECT COUNT(*) FROM sqlite_master").fetchone()[0]:
            return 0
        if application != APPLICATION_ID:
            raise ClapviewError(f"{path} is not a clapview database (another application's "
                                "SQLite file); nothing was changed")
        if version > SCHEMA_VERSION:
            raise ClapviewError(f"{path} was made by a newer clapview (schema {version}; "
                                f"this one knows {SCHEMA_VERSION}): update clapview")
        return version

    def sessions_of(self, participant, protocol_name):
        return self.connection.execute(
            "SELECT id, finished_at FROM sessions WHERE participant = ? AND protocol = ? "
            "ORDER BY id", (participant, protocol_name)).fetchall()

    def session(self, session_id):
        row = self.connection.execute(
            "SELECT participant, protocol, experiment, seed, plan, simulated, finished_at "
            "FROM sessions WHERE id = ?", (session_id,)).fetchone()
        participant, protocol, experiment, seed, plan, simulated, finished = row
        return {"participant": participant, "protocol": protocol, "experiment": experiment,
                "seed": seed, "plan": Plan.from_json(json.loads(plan)),
                "simulated": bool(simulated), "finished": finished is not None}

    def presented(self, session_id, trial):
        return self.connection.execute(
            "SELECT 1 FROM presentations WHERE session_id = ? AND trial = ? AND finished_at "
            "IS NOT NULL", (session_id, trial)).fetchone() is not None

    def answers(self, session_id, trial, phase):
        """The latest answer per item: {item: score}."""
        rows = self.connection.execute(
            "SELECT item, score FROM answers WHERE session_id = ? AND trial = ? AND phase = ? "
            "ORDER BY id", (session_id, trial, phase)).fetchall()
        return dict(rows)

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

    def close(self):
        self.connection.close()
        self._cleanup()

    def _cleanup(self):
        pass


class ReadOnlyDatabase(_Reader):
    """A ratings database opened for reading only: the file, its folder and its WAL are
    never written, so an archived study (a read-only file, `chattr +i`, a read-only
    mount) reads as well as a live one.

    With no `-wal` beside it no connection has the file open (SQLite removes the WAL when
    the last one closes), so the file is whole and is read as immutable: nothing is made
    beside it. With one (a session running, or killed before SQLite folded its WAL in),
    SQLite's `mode=ro`, which reads the WAL too; where even that cannot open (the `-shm`
    cannot be made: a read-only folder), a private copy of the file and its WAL."""

    def __init__(self, path, being_made=False):
        """`being_made`: an SQLite file with no tables yet passes (for a check only)."""
        self.path = Path(path)
        self._copy = None
        _check_header(self.path)
        wal = database_files(self.path)[1]
        try:
            if not wal.exists():
                self.connection = self._open("immutable=1")
            else:
                try:
                    self.connection = self._open("mode=ro")
                except sqlite3.OperationalError:
                    self.connection = self._open_copy(wal)
        except sqlite3.DatabaseError as error:
            raise ClapviewError(f"{path} is not a clapview database ({error})") from None
        try:
            self._check_application(path, being_made)
        except BaseException:
            self.close()
            raise

    def _open(self, flags, path=None):
        uri = f"{Path(os.path.abspath(path or self.path)).as_uri()}?{flags}"
        connection = sqlite3.connect(uri, uri=True, timeout=30, isolation_level=None)
        try:
            connection.execute("SELECT COUNT(*) FROM sqlite_master").fetchone()
        except BaseException:
            connection.close()
            raise
        return connection

    def _open_copy(self, wal):
        self._copy = Path(tempfile.mkdtemp(prefix="clapview-read-"))
        try:
            shutil.copyfile(self.path, self._copy / "ratings.db")
            shutil.copyfile(wal, self._copy / "ratings.db-wal")
            return self._open("mode=ro", self._copy / "ratings.db")
        except (OSError, sqlite3.DatabaseError) as error:
            self._cleanup()
            raise ClapviewError(f"cannot read the database {self.path}: {error}") from None

    def _cleanup(self):
        if self._copy is not None:
            shutil.rmtree(self._copy, ignore_errors=True)
            self._copy = None


class Database(_Reader):
    """A clapview ratings database opened for a session: made when the file does not
    exist yet, brought to the current schema when it is older."""

    def __init__(self, path):
        self.path = check_writable(path)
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
            with self.transaction():  # a read-only file or folder fails here, early
                self._make_or_update(path)
        except ClapviewError:
            self.connection.close()
            raise
        except sqlite3.OperationalError as error:
            self.connection.close()
            raise ClapviewError(f"cannot write the database {path}: {error}") from None

    def _make_or_update(self, path):
        """Inside the opening transaction: a new file gets the schema (another process
        making it at the same moment waits for this one, then finds it made); an older
        schema is brought up to date; a newer one is refused."""
        db = self.connection
        if db.execute("PRAGMA application_id").fetchone()[0] != APPLICATION_ID:
            for statement in [s for s in SCHEMA.split(";") if s.strip()] + _migrations(1):
                db.execute(statement)
            db.execute(f"PRAGMA application_id = {APPLICATION_ID}")
            db.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
            return
        version = self._check_application(path)
        db.execute("UPDATE sessions SET id = id WHERE 0")  # a write, to fail early
        for statement in _migrations(version):
            db.execute(statement)
        db.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")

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
        def __init__(self, database):
            self.database = database
            self.connection = database.connection

        def __enter__(self):
            if not self.connection.in_transaction:
                try:
                    self.connection.execute("BEGIN IMMEDIATE")
                except sqlite3.Error as error:
                    raise self.database.write_failure(error) from None
                self.owner = True
            else:
                self.owner = False
            return self.connection

        def __exit__(self, kind, value, traceback):
            if not self.owner:
                return
            try:
                if kind is None:
                    self.connection.execute("COMMIT")
            except sqlite3.Error as error:
                value = error
            if self.connection.in_transaction:
                self.connection.execute("ROLLBACK")  # what failed is undone, no more
            if isinstance(value, sqlite3.Error):
                raise self.database.write_failure(value) from None

    def transaction(self):
        """BEGIN IMMEDIATE ... COMMIT: durable on return (WAL, synchronous = FULL). A
        commit the file system refuses (full, read-only, failing) is rolled back and
        raised as a FileSystemError: what was committed before it stands."""
        return self._Transaction(self)

    # SQLite's primary result codes for a file system that refuses a write
    SQLITE_FILE_SYSTEM = {13: errno.ENOSPC, 10: errno.EIO, 8: errno.EROFS}

    def write_failure(self, error):
        code = getattr(error, "sqlite_errorcode", 0) & 0xFF
        if code in self.SQLITE_FILE_SYSTEM:
            failure = OSError(self.SQLITE_FILE_SYSTEM[code], str(error))
            return files.write_failure(failure, self.path, "database")
        return ClapviewError(f"cannot write the database {self.path}: {error}")

    # sessions
    def new_session(self, participant, protocol, seed, plan, simulated):
        with self.transaction() as db:
            cursor = db.execute(
                "INSERT INTO sessions (participant, protocol, experiment, protocol_source, "
                "seed, plan, simulated, started_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                (participant, protocol.name, protocol.experiment, protocol.source, seed,
                 json.dumps(plan.to_json()), int(simulated), now()))
            return cursor.lastrowid

    def finish_session(self, session_id):
        with self.transaction() as db:
            db.execute("UPDATE sessions SET finished_at = ? WHERE id = ?", (now(), session_id))

    # runs: each start or resume of a session, with what shaped it
    def start_run(self, session_id, options, process_started=None):
        """This process's run of a session (clapview.experiment.runs holds the rules)."""
        with self.transaction() as db:
            return db.execute(
                "INSERT INTO runs (session_id, started_at, options, host, pid, "
                "process_started) VALUES (?, ?, ?, ?, ?, ?)",
                (session_id, now(), json.dumps(options, sort_keys=True), socket.gethostname(),
                 os.getpid(), process_started)).lastrowid

    def add_to_run(self, run_id, **more):
        """Facts learnt once the window is open (its size, the measured refresh)."""
        with self.transaction() as db:
            options = json.loads(db.execute("SELECT options FROM runs WHERE id = ?",
                                            (run_id,)).fetchone()[0])
            db.execute("UPDATE runs SET options = ? WHERE id = ?",
                       (json.dumps({**options, **more}, sort_keys=True), run_id))

    def end_run(self, run_id, how="finished"):
        with self.transaction() as db:
            db.execute("UPDATE runs SET ended_at = ?, ended_how = ? WHERE id = ?",
                       (now(), how, run_id))

    def interrupt_presentations(self, session_id):
        """Mark the session's presentations cut short (no end recorded) as interrupted."""
        with self.transaction() as db:
            db.execute("UPDATE presentations SET interrupted = 1 WHERE session_id = ? AND "
                       "finished_at IS NULL", (session_id,))

    # presentations
    def start_presentation(self, session_id, trial):
        """Record a presentation's start; an earlier one of the same trial left without an
        end was interrupted (the process died), and is marked so."""
        with self.transaction() as db:
            db.execute("UPDATE presentations SET interrupted = 1 WHERE session_id = ? AND "
                       "trial = ? AND finished_at IS NULL", (session_id, trial))
            return db.execute("INSERT INTO presentations (session_id, trial, started_at) "
                              "VALUES (?, ?, ?)", (session_id, trial, now())).lastrowid

    def name_frame_log(self, presentation_id, path):
        with self.transaction() as db:
            db.execute("UPDATE presentations SET frame_log = ? WHERE id = ?",
                       (str(path), presentation_id))

    def finish_presentation(self, presentation_id, frames, missed, interval_sd_ms):
        with self.transaction() as db:
            db.execute("UPDATE presentations SET finished_at = ?, frames = ?, "
                       "missed_refreshes = ?, interval_sd_ms = ? WHERE id = ?",
                       (now(), frames, missed, interval_sd_ms, presentation_id))

    # answers and sheets
    def answer(self, session_id, trial, phase, item, score):
        """One answer, durable when this returns."""
        if item not in sheet.ITEM_NUMBERS or score not in sheet.SCORES:
            raise ClapviewError(f"an answer is an item 1-19 and a score -2..2, got {item}, {score}")
        with self.transaction() as db:
            db.execute("INSERT INTO answers (session_id, trial, phase, item, score, answered_at)"
                       " VALUES (?, ?, ?, ?, ?, ?)", (session_id, trial, phase, item, score, now()))

    def complete_sheet(self, session_id, trial, phase):
        with self.transaction() as db:
            db.execute("INSERT OR IGNORE INTO sheets VALUES (?, ?, ?, ?)",
                       (session_id, trial, phase, now()))
