"""Reading a ratings database without ever writing it (SPEC section 10): the queries
every reader shares, and ReadOnlyDatabase, which export and analysis open. The writing side
(a session's) is storage.Database."""

import functools
import json
import os
import shutil
import sqlite3
import tempfile
from datetime import datetime, timezone
from pathlib import Path

from clapview.errors import ClapviewError
from clapview.experiment import sheet
from clapview.experiment import protocol as protocols
from clapview.experiment.protocol import Plan
from clapview.experiment.schema import (APPLICATION_ID, FIRST_RUN_LANG, SCHEMA_VERSION,
                                        SQLITE_MAGIC)

REVISION_TRIAL = -1
FLAGGED, EXCLUDED = 10, 11  # presentation_rows' "flagged" and "excluded" columns
PRACTICE_TRIAL = -2  # a protocol's practice presentation and sheet: kept, never exported


@functools.lru_cache(maxsize=64)
def stored_protocol(source):
    """The Protocol a session's stored text parses to (None where it no longer does):
    parsed once for all the sessions, and all the readings, that share it."""
    try:
        return protocols.parse(source)
    except ClapviewError:
        return None


def stimulus_shown(source):
    """What a session's stored protocol text showed, in words: its motion ("clap" unless
    it names another), then its protocol-wide control surrogate and the controls' seed
    where it has any: "clap", "nod", "clap, control phase (control seed 0)", "clap
    (control seed 1)" (conditions of their own control, as ii:phase). None where the text
    no longer parses."""
    proto = stored_protocol(source)
    if proto is None:
        return None
    shown = proto.motion.name if proto.motion else "clap"
    if proto.control:
        shown += f", control {proto.control}"
    if proto.control or any(":" in c for c in proto.conditions):
        shown += f" (control seed {proto.control_seed})"
    return shown


def now():
    return datetime.now(timezone.utc).isoformat(timespec="microseconds")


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

    def session_lang(self, session_id):
        """The language the session was begun in (ja, en; None where unknown): recorded
        with it, or in a database older than that record, its first run's --lang."""
        if self.has_column("sessions", "lang"):
            query = "SELECT lang FROM sessions WHERE id = ?"
        elif self.connection.execute("SELECT 1 FROM sqlite_master WHERE type = 'table' AND "
                                     "name = 'runs'").fetchone():
            query = f"SELECT ({FIRST_RUN_LANG}) FROM sessions WHERE id = ?"
        else:
            return None
        return self.connection.execute(query, (session_id,)).fetchone()[0]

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

    def has_column(self, table, column):
        return column in {row[1] for row in self.connection.execute(
            f"PRAGMA table_info({table})")}

    def has_record(self):
        """Whether the database has the participant record's table (schema 3 on)."""
        return self.connection.execute(
            "SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = "
            "'participant_fields'").fetchone() is not None

    def record(self, session_id):
        """The participant record given so far: {field: value}."""
        if not self.has_record():
            return {}
        return dict(self.connection.execute(
            "SELECT field, value FROM participant_fields WHERE session_id = ? ORDER BY "
            "rowid", (session_id,)).fetchall())

    def record_rows(self, include_simulated=False):
        """The participants table: (participant, experiment, field, value), one row per
        field of each session's record, simulated sessions only when asked for."""
        if not self.has_record():
            return []
        return self.connection.execute(
            "SELECT s.participant, s.experiment, f.field, f.value FROM participant_fields f "
            "JOIN sessions s ON s.id = f.session_id WHERE s.simulated = 0 OR ? "
            "ORDER BY s.id, f.rowid", (int(include_simulated),)).fetchall()

    def status(self):
        """Every session: who, which protocol, where (lab or web), how far (sheets completed
        of those planned,
        the revision counted where there is one), interrupted presentations, the missed
        refreshes of all its presentations, its record."""
        out = []
        mode = "mode" if self.has_column("sessions", "mode") else "'lab'"
        rows = self.connection.execute(
            "SELECT id, participant, protocol, experiment, plan, simulated, started_at, "
            f"finished_at, {mode} FROM sessions ORDER BY id").fetchall()
        for session_id, participant, protocol, experiment, plan_text, simulated, started, \
                finished, where in rows:
            plan = Plan.from_json(json.loads(plan_text))
            completed, interrupted, missed = self.connection.execute(
                "SELECT (SELECT COUNT(*) FROM sheets WHERE session_id = ? AND ((trial >= 0 "
                "AND phase = 'single') OR (trial = -1 AND phase = 'revised'))), "
                "(SELECT COUNT(*) FROM presentations WHERE session_id = ? AND interrupted = 1),"
                " (SELECT COALESCE(SUM(missed_refreshes), 0) FROM presentations WHERE "
                "session_id = ?)", (session_id,) * 3).fetchone()
            dropped = self.connection.execute(
                "SELECT COALESCE(SUM(dropped_frames), 0) FROM presentations WHERE "
                "session_id = ?", (session_id,)).fetchone()[0] if self.has_column(
                    "presentations", "dropped_frames") else None
            out.append({"id": session_id, "participant": participant, "protocol": protocol,
                        "experiment": experiment, "simulated": bool(simulated), "mode": where,
                        "started_at": started, "finished": finished is not None,
                        "sheets_planned": len(plan.trials) + (1 if plan.quad else 0),
                        "sheets_completed": completed, "interrupted": interrupted,
                        "missed_refreshes": missed, "dropped_frames": dropped,
                        "record": self.record(session_id),
                        "blocks": list(dict.fromkeys(t.magnitude for t in plan.trials)),
                        "counterbalance": list(plan.blocks) if plan.blocks else None})
        return out

    def simulated_sessions(self):
        return self.connection.execute(
            "SELECT COUNT(*) FROM sessions WHERE simulated = 1").fetchone()[0]

    def presentation_rows(self, include_simulated=False):
        """Each session's finished presentations: (session, participant, experiment, trial,
        magnitude, condition ("2x2" for the revision phase), frames, missed refreshes,
        dropped frames, the figure's visual angle (degrees, None without a monitor
        profile), flagged (any drop), excluded (more drops than the protocol's
        exclude_dropped_above), the control surrogate and its seed (None: the series))."""
        dropped_column, angle_column, control_column, seed_column = (
            name if self.has_column("presentations", name) else "NULL"
            for name in ("dropped_frames", "figure_deg", "control", "control_seed"))
        rows = []
        for session_id, participant, experiment, plan, source in self.connection.execute(
                "SELECT id, participant, experiment, plan, protocol_source FROM sessions "
                "WHERE simulated = 0 OR ? ORDER BY id", (int(include_simulated),)).fetchall():
            plan = Plan.from_json(json.loads(plan))
            proto = stored_protocol(source)
            limit = proto.exclude_dropped_above if proto else None
            where = {t.index: (t.magnitude, t.condition) for t in plan.trials}
            if plan.quad:
                where[REVISION_TRIAL] = (plan.trials[0].magnitude, "2x2")
            for trial, frames, missed, dropped, angle, control, seed in self.connection.execute(
                    f"SELECT trial, frames, missed_refreshes, {dropped_column}, "
                    f"{angle_column}, {control_column}, {seed_column} FROM "
                    "presentations WHERE session_id = ? AND finished_at IS NOT NULL ORDER BY "
                    "id", (session_id,)).fetchall():
                if trial not in where:
                    continue
                flagged = bool(dropped)
                excluded = limit is not None and dropped is not None and dropped > limit
                rows.append((session_id, participant, experiment, trial, *where[trial], frames,
                             missed, dropped, angle, int(flagged), int(excluded), control,
                             seed))
        return rows

    def session_stimuli(self, include_simulated=False):
        """What each session's protocol showed: (participant, experiment, protocol,
        stimulus) with `stimulus_shown`'s words (None where the text no longer parses)."""
        return [(participant, experiment, name, stimulus_shown(source))
                for participant, experiment, name, source in self.connection.execute(
                    "SELECT participant, experiment, protocol, protocol_source FROM sessions "
                    "WHERE simulated = 0 OR ? ORDER BY id", (int(include_simulated),))]

    def tidy_rows(self, include_simulated=False, presentations=None):
        """SPEC section 11's tidy table, then where each session ran ('lab' or 'web') and
        what it showed (`stimulus_shown`; empty where its protocol no longer parses):
        the final single sheets, and for experiment 2 the revised ones (an item not
        revised keeps its first answer). Simulated participants'
        sessions are left out unless asked for: demos never mix with real data. A sheet
        whose presentation dropped more frames than its protocol's exclude_dropped_above
        is left out (presentation_rows lists it; `presentations`: its rows, where the
        caller has them already)."""
        rows = []
        if presentations is None:
            presentations = self.presentation_rows(include_simulated)
        excluded = {(r[0], r[3]) for r in presentations if r[EXCLUDED]}
        mode = "mode" if self.has_column("sessions", "mode") else "'lab'"
        sessions = self.connection.execute(
            f"SELECT id, participant, experiment, plan, {mode}, protocol_source FROM "
            "sessions WHERE simulated = 0 OR ? ORDER BY id", (int(include_simulated),)).fetchall()
        for session_id, participant, experiment, plan_text, where, source in sessions:
            plan = Plan.from_json(json.loads(plan_text))
            shown = stimulus_shown(source) or ""
            for trial in plan.trials:
                if not self.sheet_completed(session_id, trial.index, "single"):
                    continue
                if (session_id, trial.index) in excluded:
                    continue
                first = self.answers(session_id, trial.index, "single")
                rows += [(participant, experiment, trial.magnitude, trial.condition, "single",
                          item, first[item], where, shown) for item in sheet.ITEM_NUMBERS]
                if plan.quad and self.sheet_completed(session_id, REVISION_TRIAL, "revised"):
                    revised = self.answers(session_id, trial.index, "revised")
                    rows += [(participant, experiment, trial.magnitude, trial.condition,
                              "revised", item, revised.get(item, first[item]), where, shown)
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
