"""`clapview web release DB WHO`: a participant's web session let go of the browser it
began in, so that the next browser that opens the study's link goes on with it.

`web serve` reaches a session only with the token its first page was given (kept in that
browser), so a participant who opens the link in another browser is refused there, and
that page shows the code `lockout_code` gives. Releasing forgets the token (its hash, the
only thing deleted); the next page that starts that participant's session is given a new
token and goes on at the step the database says is next. Nothing the session stored is
touched.
"""

import hashlib
import re

from clapview.errors import ClapviewError
from clapview.experiment import tables
from clapview.experiment.reading import ReadOnlyDatabase
from clapview.experiment.storage import Database, check_writable
from clapview.files import check_input

# no I or O: a code read aloud or copied by hand is not taken for 1 or 0
CODE_LETTERS = "ABCDEFGHJKLMNPQRSTUVWXYZ"
CODE = re.compile(r"(\d{1,12})-([A-Z]{3})")


def lockout_code(session_id, participant):
    """The short code a locked-out page shows: the session's number, then three letters of
    a hash of it and the participant's id (a mistyped number is refused, not taken for
    another participant's session)."""
    digest = hashlib.sha256(f"{session_id}:{participant}".encode()).digest()
    return f"{session_id}-" + "".join(CODE_LETTERS[b % len(CODE_LETTERS)]
                                      for b in digest[:3])


def release(database, who):
    """Release the web session that `who` names (a participant id, or the code a
    locked-out page showed); returns its status row (tables.status's). Refused
    where there is nothing to release: no such session, a lab session, a finished one, one
    no browser holds."""
    check_input(database, "database")
    check_writable(database)
    reader = ReadOnlyDatabase(database)
    try:
        session = _session_named(reader, database, who)
        status = next(s for s in tables.status(reader) if s["id"] == session)
        # a database from before web sessions has no tokens table (and no web sessions)
        held = status["mode"] == "web" and reader.web_token_hash(session) is not None
    finally:
        reader.close()
    named = f"session {session} ({status['participant']}, {status['protocol']})"
    if status["mode"] != "web":
        raise ClapviewError(f"{named} is a lab session: it resumes in the lab (clapview "
                            "experiment run), not in a browser")
    if status["finished"]:
        raise ClapviewError(f"{named} has finished: there is nothing to resume")
    if not held:
        raise ClapviewError(f"{named} is released already: the next browser that opens "
                            "its link goes on with it")
    db = Database(database)
    try:
        db.forget_web_token(session)
    finally:
        db.close()
    return status


def _session_named(reader, database, who):
    """The session `who` names: the participant's latest (as `web serve` resumes it), or
    the one whose code it is."""
    rows = reader.latest_sessions(who)
    if len(rows) > 1:
        codes = " or ".join(lockout_code(session, who) for _, session in rows)
        raise ClapviewError(f"participant {who!r} has sessions of {len(rows)} protocols "
                            f"in {database} ({', '.join(p for p, _ in rows)}): name the "
                            f"one to release by the code its page showed ({codes})")
    if rows:
        return rows[0][1]
    code = CODE.fullmatch(who.strip().upper())
    if code:
        participant = reader.participant_of(int(code[1]))
        if participant is not None and lockout_code(int(code[1]), participant) == code[0]:
            return int(code[1])
        raise ClapviewError(f"{who} is no session's code in {database} (check it against "
                            "the page: a number, a dash and three letters)")
    raise ClapviewError(f"{database} holds no session of participant {who!r} (clapview "
                        "experiment status lists them)")
