"""`clapview web serve SITE --data DB`: a built site served, and each participant's trials
stored the moment they arrive, in the local runner's database (its schema, its steps, its
durability: a request returns once what it carried is committed and synced).

Starlette on uvicorn. What a request meets before anything is stored:
- a participant's session is reached only with the unguessable token issued when it
  began (its SHA-256 is stored, not the token); another participant's token reaches only
  that participant's session, and a second page for the same participant id without the
  token is refused, with a code the experimenter can release the session by (`clapview
  web release`: then the next page that starts it is given a new token);
- every body is JSON of a known shape, within a size limit, read within a time limit; its
  fields are exactly the ones expected (none unknown, none missing), checked against the
  protocol and the session's steps (a trial of its plan, the step it is at, items 1-19,
  scores -2..2);
- a trial sent twice is the same trial: a sheet or a presentation already stored is not
  stored again, and the answer says so (a page that retries after a lost reply is safe);
- files are served from the site folder only (Starlette's StaticFiles: no path outside
  it, encoded or not), with no CORS headers at all (the page is same-origin);
- the experimenter's status page needs the secret printed at start;
- every refusal is logged, one line with its reason.
"""

import asyncio
import hmac
import html
import json
import secrets
import socket
import statistics
import sys
from pathlib import Path

from clapview.errors import ClapviewError
from clapview.experiment import protocol as protocols
from clapview.experiment import tables
from clapview.experiment.reading import PRACTICE_TRIAL, REVISION_TRIAL, ReadOnlyDatabase
from clapview.experiment.runs import participant_index
from clapview.experiment.session import SessionSteps
from clapview.experiment.storage import Database, frame_log_folder
from clapview.files import csv_bytes, write_atomic
from clapview.web import checks
from clapview.web.checks import Refused
from clapview.web.release import lockout_code

BODY_TIMEOUT_S = 10.0  # a body not read whole by then is refused (408)
LIMITS = {"start": 4 * 1024, "screen": 4 * 1024, "record": 4 * 1024, "sheet": 16 * 1024,
          "break": 1024,
          "revision": 64 * 1024, "finish": 1024,
          "presentation": 4 * 1024 * 1024}  # intervals encoded: a few bytes a frame
MAX_FRAMES = 3600 * 500  # a presentation's frames, at most


class Study:
    """The site's protocol and the database its participants' trials go to."""

    def __init__(self, protocol, database, log=sys.stderr):
        self.protocol = protocol
        self.database = database
        self.log = log
        Database(database).close()  # made (or brought up to date) now, refused now

    @classmethod
    def of_site(cls, site, database, log=sys.stderr):
        """The study of a built site (its site.json names the protocol and holds its text)."""
        built = json.loads((Path(site) / "site.json").read_text(encoding="utf-8"))
        return cls(protocols.parse(built["protocol_source"], built["protocol"]), database, log)

    def refuse(self, request, error):
        print(f"clapview web: refused {request.method} {request.url.path} from "
              f"{request.client.host if request.client else '?'}: {error.status} "
              f"{error.reason}", file=self.log, flush=True)

    # each request opens the database, does its work in one transaction, and closes it
    def start(self, body):
        body = checks.fields(body, ("participant",), ("token", "lang"))
        participant = checks.participant(body["participant"])
        token = body.get("token")
        # the page's language; a site built by an older clapview sends none
        lang = checks.lang(body["lang"]) if "lang" in body else None
        db = Database(self.database)
        try:
            with db.transaction():
                existing = db.sessions_of(participant, self.protocol.name)
                if existing:
                    session_id, finished = existing[-1]
                    if finished:
                        raise Refused(409, f"participant {participant!r} has finished",
                                      finished=True)
                    held = db.web_token_hash(session_id)
                    if held is None and db.session_mode(session_id) != "web":
                        raise Refused(409, f"participant {participant!r} has a lab session "
                                           "of this study; it resumes in the lab", lab=True)
                    if held is None:  # released (clapview web release): this page takes it
                        token = self._issue(db, session_id)
                    elif not isinstance(token, str) or \
                            not hmac.compare_digest(held, checks.token_hash(token)):
                        code = lockout_code(session_id, participant)
                        raise Refused(409, f"participant {participant!r} has a session "
                                           "already; it resumes only on the page it began "
                                           "on, or in the next browser once released "
                                           f"(clapview web release DB {code})", code=code)
                    if lang and db.session_lang(session_id) is None:  # unknown: the page's
                        db.set_session_lang(session_id, lang)
                else:
                    seed = secrets.randbelow(2**31)
                    index = participant_index(db, self.protocol.name, participant, False)
                    session_id = db.new_session(participant, self.protocol, seed,
                                                protocols.plan(self.protocol, seed, index),
                                                False, lang, mode="web")
                    token = self._issue(db, session_id)
            return {"token": token, **self._state(db, session_id)}
        finally:
            db.close()

    @staticmethod
    def _issue(db, session_id):
        """A new token for the session (its hash stored): the page that holds it reaches
        the session, no other."""
        token = secrets.token_urlsafe(32)
        db.issue_web_token(session_id, checks.token_hash(token))
        return token

    def _session(self, db, token):
        if not isinstance(token, str):
            raise Refused(401, "no session token")
        row = db.web_token_session(checks.token_hash(token))
        if row is None or row[1] != self.protocol.name:  # another site's, on a shared database
            raise Refused(403, "the session token is not one this server issued")
        return row[0]

    def _state(self, db, session_id):
        steps = SessionSteps(db, session_id, self.protocol)
        step = steps.next_step()
        plan = steps.plan
        practice = steps.practice
        return {"session": session_id,
                "plan": {"trials": [[t.index, t.magnitude, t.condition] for t in plan.trials],
                         "quad": list(plan.quad)},
                "practice": [practice.index, practice.magnitude, practice.condition]
                if practice else None,
                "presentation_s": self.protocol.presentation_s,
                "step": {"kind": step.kind,
                         "trial": step.trial.index if step.trial else None,
                         "field": step.field.name if step.field else None},
                "sheets": {t.index: steps.sheet(t.index) for t in plan.trials
                           if db.sheet_completed(session_id, t.index, "single")}}

    def act(self, kind, token, body):
        """One trial's data of the session `token` names; returns its state after."""
        db = Database(self.database)
        try:
            with db.transaction():
                session_id = self._session(db, token)
                repeated = self.apply(db, session_id, kind, body)
            return {**self._state(db, session_id), "repeated": repeated}
        finally:
            db.close()

    def apply(self, db, session_id, kind, body):
        """One step's data checked against the session's next step and stored; True where
        it had been stored already (the same trial sent again)."""
        steps = SessionSteps(db, session_id, self.protocol)
        return getattr(self, f"_{kind}")(db, session_id, steps, steps.next_step(), body)

    def _screen(self, db, session_id, steps, step, body):
        """The browser's screen as the page measured it before the first presentation:
        kept with the session (its runs table, as a run's options), refused where the
        protocol needs a faster refresh or a fullscreen window."""
        body = checks.fields(body, ("refresh_hz", "width", "height", "device_pixel_ratio",
                                    "fullscreen", "user_agent"))
        refresh_hz = checks.number(body["refresh_hz"], 1, 1000, "refresh_hz")
        for name in ("width", "height"):
            checks.whole(body[name], 1, 100_000, name)
        checks.number(body["device_pixel_ratio"], 0.1, 16, "device_pixel_ratio")
        if not isinstance(body["fullscreen"], bool):
            raise Refused(422, "fullscreen must be true or false")
        if not isinstance(body["user_agent"], str) or len(body["user_agent"]) > 1000:
            raise Refused(422, "user_agent must be text of at most 1000 characters")
        needed = self.protocol.min_refresh_hz
        if needed and refresh_hz < needed:
            raise Refused(409, f"this study needs a screen refreshing at {needed:g} Hz or "
                               f"faster; this one refreshes at {refresh_hz:.1f} Hz")
        if self.protocol.fullscreen and not body["fullscreen"]:
            raise Refused(409, "this study is shown in a fullscreen window only")
        return not db.web_run(session_id, {"mode": "web", **body})  # False: sent again

    def _record(self, db, session_id, steps, step, body):
        body = checks.fields(body, ("field", "value"))
        if step.kind != "record" or step.field.name != body["field"]:
            if body["field"] in db.record(session_id):
                return True  # given already
            raise Refused(409, f"the session is not asking for {body['field']!r} now")
        if not isinstance(body["value"], str) or not steps.give_record(step.field,
                                                                       body["value"]):
            raise Refused(422, f"{body['value']!r} is not an answer to {body['field']!r}")
        return False

    def _trial(self, steps, index):
        """The trial of the session's plan (or its practice) that `index` names."""
        index = checks.whole(index, PRACTICE_TRIAL, 10**6, "trial")
        for trial in steps.plan.trials + ((steps.practice,) if steps.practice else ()):
            if trial.index == index:
                return trial
        raise Refused(422, f"trial {index!r} is not in this session's plan")

    def _presentation(self, db, session_id, steps, step, body):
        body = checks.fields(body, ("trial", "frames", "intervals", "dropped_frames",
                                    "width", "height", "device_pixel_ratio", "hidden"))
        shown = self._trial(steps, body["trial"])
        trial = shown.index
        frames = checks.whole(body["frames"], 1, MAX_FRAMES, "frames")
        intervals_us = checks.intervals(body["intervals"], frames - 1)
        # the page's rule, on the same whole microseconds: an interval over drop_threshold
        # x the median one
        refresh_us = sorted(intervals_us)[len(intervals_us) // 2] if intervals_us else 0
        drops = [interval > self.protocol.drop_threshold * refresh_us
                 for interval in intervals_us]
        dropped = checks.whole(body["dropped_frames"], 0, frames, "dropped_frames")
        if dropped != sum(drops):
            raise Refused(422, f"dropped_frames is {dropped}, but the intervals hold "
                               f"{sum(drops)} over drop_threshold "
                               f"{self.protocol.drop_threshold:g} x their median")
        for name in ("width", "height"):
            checks.whole(body[name], 1, 100_000, name)
        checks.number(body["device_pixel_ratio"], 0.1, 16, "device_pixel_ratio")
        if not isinstance(body["hidden"], bool):
            raise Refused(422, "hidden must be true or false")
        if db.presented(session_id, trial):
            return True
        if step.kind != "present" or step.trial.index != trial:
            raise Refused(409, f"trial {trial} is not the one to present now")
        presentation = db.start_presentation(session_id, trial,
                                             *self.protocol.control_of([shown.condition]))
        log = self._frame_log(session_id, trial, presentation, intervals_us, drops)
        db.name_frame_log(presentation, log)
        if body["hidden"]:  # the tab lost sight of it: shown again, this one kept as cut
            db.interrupt_presentation(presentation)
            return False
        sd = statistics.pstdev(intervals_us) / 1000 if intervals_us else 0.0
        db.finish_presentation(presentation, frames, None, sd, dropped)
        return False

    def _frame_log(self, session_id, trial, presentation, intervals_us, drops):
        """The presentation's intervals as a CSV beside the database, as the local runner
        keeps its frame logs."""
        path = frame_log_folder(self.database) / \
            f"session{session_id}-trial{trial}-presentation{presentation}-web.csv"
        rows = [(0, "", 0)] + [(k, f"{interval / 1000:.3f}", int(drop))
                               for k, (interval, drop) in enumerate(zip(intervals_us, drops),
                                                                    start=1)]
        write_atomic(path, csv_bytes(["frame", "interval_ms", "dropped"], rows))
        return path

    def _sheet(self, db, session_id, steps, step, body):
        body = checks.fields(body, ("trial", "answers"))
        trial = self._trial(steps, body["trial"]).index
        answers = checks.answers(body["answers"])
        if db.sheet_completed(session_id, trial, "single"):
            return True
        if step.kind != "rate" or step.trial.index != trial:
            raise Refused(409, f"trial {trial}'s sheet is not the one to fill in now")
        sheet_now = steps.sheet(trial)
        for item, score in sorted(answers.items()):
            steps.give(sheet_now, trial, "single", item, score)
        steps.complete(trial)
        return False

    def _break(self, db, session_id, steps, step, body):
        body = checks.fields(body, ("trial",))
        trial = checks.whole(body["trial"], 0, 10**6, "trial")
        if db.break_taken(session_id, trial):
            return True
        if step.kind != "break" or step.trial.index != trial:
            raise Refused(409, f"no break is due before trial {trial}")
        steps.complete_break(trial)
        return False

    def _revision(self, db, session_id, steps, step, body):
        body = checks.fields(body, ("sheets",))
        if db.sheet_completed(session_id, REVISION_TRIAL, "revised"):
            return True
        if step.kind != "revise":
            raise Refused(409, "the revision phase is not now")
        trials = {t.index for t in steps.quadrant_trials()}
        sheets = body["sheets"]
        if not isinstance(sheets, dict) or set(sheets) != {str(t) for t in trials}:
            raise Refused(422, f"sheets must give the four revised sheets, trials "
                               f"{sorted(trials)}")
        for trial, answers in sorted(sheets.items()):
            revised = steps.sheet(int(trial), "revised")
            for item, score in sorted(checks.answers(answers).items()):
                steps.give(revised, int(trial), "revised", item, score)
        steps.complete(REVISION_TRIAL, "revised")
        return False

    def _finish(self, db, session_id, steps, step, body):
        checks.fields(body, ())
        if db.session(session_id)["finished"]:
            return True
        if step.kind != "finished":
            raise Refused(409, f"the session is not done: next is {step.kind}")
        steps.finish()
        return False

    def status(self):
        """Every web session: participant, sheets done of planned, finished."""
        db = ReadOnlyDatabase(self.database)
        try:
            return tables.status(db)
        finally:
            db.close()


def create_app(site, database, secret, log=sys.stderr, body_timeout_s=BODY_TIMEOUT_S):
    """The Starlette application of `clapview web serve`."""
    from starlette.applications import Starlette
    from starlette.responses import HTMLResponse, JSONResponse
    from starlette.routing import Mount, Route
    from starlette.staticfiles import StaticFiles

    study = Study.of_site(site, database, log)

    def endpoint(kind):
        async def handle(request):
            try:
                body = await checks.read_json(request, LIMITS[kind], body_timeout_s)
                if kind == "start":
                    result = await asyncio.to_thread(study.start, body)
                else:
                    header = request.headers.get("authorization", "")
                    token = header[7:] if header.startswith("Bearer ") else None
                    result = await asyncio.to_thread(study.act, kind, token, body)
                return JSONResponse(result)
            except Refused as error:
                study.refuse(request, error)
                return JSONResponse({"error": error.reason, **error.details},
                                    status_code=error.status)
            except ClapviewError as error:  # the database refused (a full disk, say)
                refused = Refused(503, str(error))
                study.refuse(request, refused)
                return JSONResponse({"error": refused.reason}, status_code=503)
        return handle

    async def status_page(request):
        given = request.query_params.get("secret", "")
        if not hmac.compare_digest(given.encode(), secret.encode()):
            study.refuse(request, Refused(403, "the status page's secret is wrong"))
            return JSONResponse({"error": "forbidden"}, status_code=403)
        rows = await asyncio.to_thread(study.status)
        lines = "".join(
            f"<tr><td>{html.escape(r['participant'])}</td><td>{r['sheets_completed']} of "
            f"{r['sheets_planned']}</td><td>{'finished' if r['finished'] else ''}</td></tr>"
            for r in rows)
        return HTMLResponse(f"<!DOCTYPE html><meta charset='utf-8'><title>clapview: "
                            f"{html.escape(study.protocol.name)}</title><table><tr><th>participant"
                            f"</th><th>sheets</th><th></th></tr>{lines}</table>")

    api = [Route(f"/{kind}", endpoint(kind), methods=["POST"]) for kind in LIMITS]
    routes = [Mount("/api", routes=api),  # its own mount: a wrong method is 405, not a file
              Route("/status", status_page, methods=["GET"]),
              Mount("/", StaticFiles(directory=str(site), html=True))]
    return Starlette(routes=routes)


def serve(site, database, host="127.0.0.1", port=8000, log=sys.stderr):
    """Run the server until interrupted; prints where, and the status page's secret. The
    address is taken before anything is made: one that cannot be had (a name that does not
    resolve, a port in use) is refused and leaves no database behind."""
    import uvicorn

    try:
        family = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)[0][0]
        listener = socket.socket(family, socket.SOCK_STREAM)
        listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        listener.bind((host, port))
    except OSError as error:
        raise ClapviewError(f"cannot listen on {host}:{port}: "
                            f"{error.strerror or error}") from None
    try:
        secret = secrets.token_urlsafe(16)
        app = create_app(site, database, secret, log)
        print(f"clapview web: serving {site} on http://{host}:{port}/ (trials into "
              f"{database}); status: http://{host}:{port}/status?secret={secret}",
              file=log, flush=True)
        config = uvicorn.Config(app, log_level="warning", timeout_keep_alive=5,
                                limit_concurrency=200)
        uvicorn.Server(config).run(sockets=[listener])
    except KeyboardInterrupt:
        # uvicorn shuts down on SIGINT or SIGTERM, then raises the signal again for the
        # process's own handler: for a server that is its normal end, not an interruption
        print("clapview web: stopped", file=log, flush=True)
    finally:
        listener.close()
