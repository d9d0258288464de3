"""`clapview web serve`: participants' trials stored through its API in the local
runner's database, resumed, never stored twice; hostile requests refused as a table, with
nothing stored, nothing outside the site served and the server answering afterwards;
many participants at once."""

import csv
import json
import socket
import sqlite3
import subprocess
import sys
import threading
import time

import pytest
from helpers import as_from_a_shell, run_clapview
from web_client import Server, complete, encode_intervals, presentation, sheet_of

from clapview.web import build

pytest.importorskip("uvicorn", reason="uvicorn is not installed (pip install clapview)")


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    folder = tmp_path_factory.mktemp("web") / "site"
    build.build_site("exp2", folder, "en")
    (folder.parent / "outside.txt").write_text(OUTSIDE)  # beside the site: never served
    return folder


@pytest.fixture
def served(site, tmp_path):
    server = Server(site, tmp_path / "web.db")
    yield server, tmp_path / "web.db"
    server.stop()


def stored(database):
    """Everything a participant's data lives in, as rows."""
    with sqlite3.connect(f"file:{database}?mode=ro", uri=True) as connection:
        return {table: connection.execute(f"SELECT * FROM {table} ORDER BY rowid").fetchall()
                for table in ("sessions", "presentations", "answers", "sheets", "breaks",
                              "participant_fields", "web_tokens", "runs")}


def test_a_participant_completes_experiment_2_and_the_data_read_as_a_labs(served, tmp_path):
    server, database = served
    token, state = complete(server, "W1", seed=5)
    assert state["step"]["kind"] == "finished"
    tables = stored(database)
    (session,) = tables["sessions"]
    assert session[1] == "W1" and session[10] == "web" and session[9] is not None  # finished
    assert len(tables["presentations"]) == 4 and len(tables["sheets"]) == 5
    plan = json.loads(session[6])
    # every single sheet as sent, and the revision where it changed the sheet
    out = tmp_path / "ratings.csv"
    done = run_clapview("experiment", "export",
                           str(database), "--out", str(out))
    assert done.returncode == 0, done.stderr
    rows = list(csv.DictReader(open(out)))
    single = {(int(r["item"]), r["condition"]): int(r["score"]) for r in rows
              if r["phase"] == "single"}
    for index, (magnitude, condition) in enumerate(plan["trials"]):
        for item, score in sheet_of(5, index).items():
            assert single[(int(item), condition)] == score
    revised = [r for r in rows if r["phase"] == "revised"]
    assert len(revised) == 4 * 19 and {r["mode"] for r in rows} == {"web"}
    # each presentation's frame intervals, kept beside the database as the runner's logs
    logs = sqlite3.connect(database).execute("SELECT frame_log FROM presentations").fetchall()
    for (log,) in logs:
        lines = list(csv.DictReader(open(log)))
        assert len(lines) == 12 and sum(int(r["dropped"]) for r in lines) == 1
    presented = sqlite3.connect(database).execute(
        "SELECT frames, dropped_frames, interrupted FROM presentations").fetchall()
    assert presented == [(12, 1, 0)] * 4
    status = run_clapview("experiment", "status",
                             str(database), "--json")
    (session,) = json.loads(status.stdout)
    assert session["mode"] == "web" and session["finished"] and session["sheets_completed"] == 5
    text = run_clapview("experiment", "status",
                           str(database)).stdout
    assert "W1 (exp2, experiment 2, web): 5 of 5 sheets, finished" in text


def test_closing_the_page_resumes_at_the_next_sheet_with_nothing_stored_twice(served):
    server, database = served
    token, state = complete(server, "W2", seed=9, stop_after_sheets=2)
    assert state["step"] == {"kind": "rate", "trial": 2, "field": None}
    before = stored(database)
    # the page opened again: its token (kept in the browser) resumes the session
    status, again, _ = server.post("start", {"participant": "W2", "token": token})
    assert status == 200 and again["step"] == state["step"]
    assert sorted(map(int, again["sheets"])) == [0, 1]
    # a sheet sent twice (a reply lost) is stored once
    status, reply, _ = server.post("sheet", {"trial": 1, "answers": sheet_of(9, 1)}, token)
    assert status == 200 and reply["repeated"]
    assert stored(database) == before
    # without the token, the same id reaches nothing
    status, reply, _ = server.post("start", {"participant": "W2"})
    assert status == 409 and "resumes only on the page it began on" in reply["error"]
    token, state = complete(server, "W2", seed=9, token=token)
    assert state["step"]["kind"] == "finished"
    tables = stored(database)
    assert len(tables["sessions"]) == 1 and len(tables["sheets"]) == 5
    assert len(tables["answers"]) == len(set((r[1], r[2], r[3], r[4]) for r in
                                             tables["answers"]))  # each (trial, item) once


def test_a_page_in_another_browser_gets_a_code_and_goes_on_once_released(served):
    from clapview.web.release import lockout_code

    server, database = served
    token, state = complete(server, "R1", seed=4, stop_after_sheets=2)
    before = stored(database)
    (session,) = [row[0] for row in before["sessions"]]
    status, reply, _ = server.post("start", {"participant": "R1"})  # another browser
    assert status == 409 and reply["code"] == lockout_code(session, "R1")
    assert reply["code"] in reply["error"] and stored(database) == before
    done = run_clapview("web", "release", str(database), reply["code"])
    assert done.returncode == 0, done.stderr
    assert f"session {session} (R1, exp2) released at 2 of 5 sheets" in done.stdout
    # the next page that starts it is given a new token, at the step it had reached
    status, again, _ = server.post("start", {"participant": "R1"})
    assert status == 200 and again["token"] != token and again["step"] == state["step"]
    status, reply, _ = server.post("sheet", {"trial": state["step"]["trial"],
                                             "answers": sheet_of(4, 2)}, token)
    assert status == 403  # the first page's token reaches nothing now
    # nothing stored was lost or changed: only the token's hash is another
    after = stored(database)
    assert {k: v for k, v in after.items() if k != "web_tokens"} == \
        {k: v for k, v in before.items() if k != "web_tokens"}
    _, state = complete(server, "R1", seed=4, token=again["token"])
    assert state["step"]["kind"] == "finished" and len(stored(database)["sheets"]) == 5
    # a finished participant's other browser is told so, with no code to release
    status, reply, _ = server.post("start", {"participant": "R1"})
    assert status == 409 and reply["finished"] is True and "code" not in reply


def test_a_web_session_records_the_language_of_its_page(served):
    server, database = served
    tokens = {participant: complete(server, participant, seed=2, stop_after_sheets=1,
                                    lang=lang)[0]
              for participant, lang in (("J1", "ja"), ("E1", "en"), ("U1", None))}
    languages = dict(sqlite3.connect(database).execute("SELECT participant, lang FROM sessions"))
    assert languages == {"J1": "ja", "E1": "en", "U1": None}  # U1: a page that sent none
    # a session of no known language takes that of the page it resumes on; a known one
    # keeps its own
    for participant in ("U1", "E1"):
        body = {"participant": participant, "token": tokens[participant], "lang": "ja"}
        assert server.post("start", body)[0] == 200
    languages = dict(sqlite3.connect(database).execute("SELECT participant, lang FROM sessions"))
    assert languages == {"J1": "ja", "E1": "en", "U1": "ja"}


def test_a_lab_session_is_not_taken_over_by_a_page(served):
    from clapview.experiment import protocol
    from clapview.experiment.storage import Database

    server, database = served
    proto = protocol.load("exp2")
    db = Database(database)
    db.new_session("L1", proto, 1, protocol.plan(proto, 1), False)
    db.close()
    before = stored(database)
    status, reply, _ = server.post("start", {"participant": "L1"})
    assert status == 409 and "lab session" in reply["error"] and "code" not in reply
    assert reply["lab"] is True  # the page says it in its own language
    assert stored(database) == before


def test_a_presentation_in_a_hidden_tab_is_marked_and_shown_again(served):
    server, database = served
    status, state, _ = server.post("start", {"participant": "W3"})
    token = state["token"]
    for field, value in (("age", "30"), ("sex", "female")):
        state = server.post("record", {"field": field, "value": value}, token)[1]
    trial = state["step"]["trial"]
    status, state, _ = server.post("presentation", presentation(trial, hidden=True), token)
    assert status == 200 and state["step"] == {"kind": "present", "trial": trial,
                                               "field": None}
    status, state, _ = server.post("presentation", presentation(trial), token)
    assert state["step"]["kind"] == "rate"
    rows = sqlite3.connect(database).execute(
        "SELECT trial, interrupted, finished_at IS NOT NULL FROM presentations").fetchall()
    assert rows == [(trial, 1, 0), (trial, 0, 1)]


def test_a_protocols_practice_and_breaks_are_steps_on_the_web_too(tmp_path):
    toml = tmp_path / "p.toml"
    toml.write_text('name = "p"\nexperiment = 1\npresentation_s = 9\nblind = true\n'
                    'order = "random"\nmagnitudes = ["medium"]\nconditions = ["i", "ii", '
                    '"iii"]\nrevision = false\npractice = "x"\nbreak_every = 2\n')
    build.build_site(str(toml), tmp_path / "site", "en")
    server = Server(tmp_path / "site", tmp_path / "web.db")
    try:
        _, state = complete(server, "Q1", seed=3)
    finally:
        server.stop()
    assert state["practice"][0] == -2 and state["practice"][2] == "x"
    tables = stored(tmp_path / "web.db")
    assert sorted((t, p) for _, t, p, _ in tables["sheets"]) == [
        (-2, "single"), (0, "single"), (1, "single"), (2, "single")]
    assert [t for _, t, _ in tables["breaks"]] == [2]
    assert sorted(row[2] for row in tables["presentations"]) == [-2, 0, 1, 2]


def _slow_request(port, declared, sent):
    """Headers promising `declared` body bytes, then only `sent`: the server must give up."""
    with socket.create_connection(("127.0.0.1", port), timeout=30) as connection:
        connection.sendall(b"POST /api/start HTTP/1.1\r\nHost: x\r\nContent-Type: "
                           b"application/json\r\nContent-Length: " + str(declared).encode()
                           + b"\r\n\r\n" + b"x" * sent)
        started = time.monotonic()
        reply = connection.recv(4096)
        return reply.split(b"\r\n", 1)[0], time.monotonic() - started


TOKEN, OTHER = "token", "other"  # stand-ins, replaced by the real ones
OUTSIDE = "a file beside the site folder"
SHEET = {"trial": 0, "answers": sheet_of(1, 0)}
HOSTILE = [
    # (method, path, body, token, extra headers or raw body, status, words)
    ("POST", "/api/sheet", SHEET, None, None, 401, "no session token"),
    ("POST", "/api/sheet", SHEET, "forged-token", None, 403, "not one this server issued"),
    ("POST", "/api/presentation", presentation(1), TOKEN, None, 409, "not the one to present"),
    ("POST", "/api/sheet", {"trial": 0, "answers": {**sheet_of(1, 0), "3": 7}}, TOKEN, None,
     422, "item 3's score"),
    ("POST", "/api/sheet", {"trial": 0, "answers": {**sheet_of(1, 0), "3": "2"}}, TOKEN,
     None, 422, "item 3's score"),
    ("POST", "/api/sheet", {"trial": 0, "answers": {**sheet_of(1, 0), "3": 1.5}}, TOKEN,
     None, 422, "item 3's score"),
    ("POST", "/api/sheet", {"trial": 0, "answers": {**sheet_of(1, 0), "3": True}}, TOKEN,
     None, 422, "item 3's score"),
    ("POST", "/api/sheet", {"trial": 0, "answers": {**sheet_of(1, 0), "20": 1}}, TOKEN, None,
     422, "every item 1-19 once"),
    ("POST", "/api/sheet", {"trial": 0, "answers": {"1": 1}}, TOKEN, None, 422,
     "every item 1-19 once"),
    ("POST", "/api/sheet", {"trial": 99, "answers": sheet_of(1, 0)}, TOKEN, None, 422,
     "not in this session's plan"),
    ("POST", "/api/sheet", {"trial": "0", "answers": sheet_of(1, 0)}, TOKEN, None, 422,
     "trial must be a whole number"),
    ("POST", "/api/sheet", {**SHEET, "phase": "revised"}, TOKEN, None, 422, "unknown fields"),
    ("POST", "/api/sheet", {"trial": 0}, TOKEN, None, 422, "missing fields"),
    ("POST", "/api/sheet", [1, 2], TOKEN, None, 422, "JSON object"),
    ("POST", "/api/sheet", SHEET, OTHER, None, 409, "not the one to fill in now"),
    ("POST", "/api/presentation", {**presentation(0), "frames": -3}, OTHER, None, 422,
     "frames must be"),
    ("POST", "/api/presentation", {**presentation(0), "frames": 13}, OTHER, None,
     422, "frames - 1 = 12 intervals"),
    ("POST", "/api/presentation", {**presentation(0), "intervals": [16.7] * 11}, OTHER,
     None, 422, "JSON object"),
    ("POST", "/api/presentation", {**presentation(0), "intervals": {
        **presentation(0)["intervals"], "deltas": "not base64!"}}, OTHER, None, 422,
     "do not decode"),
    ("POST", "/api/presentation", {**presentation(0), "intervals": {
        **presentation(0)["intervals"], "deflate": False}}, OTHER, None, 422,
     "intervals"),
    ("POST", "/api/presentation", {**presentation(0), "intervals": encode_intervals(
        [16667] * 10 + [99_000_000])}, OTHER, None, 422, "0..60 s"),
    ("POST", "/api/presentation", {**presentation(0), "dropped_frames": 0}, OTHER, None,
     422, "dropped_frames is 0, but the intervals hold 1 over drop_threshold 1.2"),
    ("POST", "/api/presentation", {**presentation(0), "refresh_hz": 60}, OTHER, None,
     422, "unknown fields"),
    ("POST", "/api/presentation", {**presentation(0), "hidden": "no"}, OTHER, None, 422,
     "hidden must be"),
    ("POST", "/api/presentation", None, OTHER, {"raw": b'{"trial": NaN}'}, 422,
     "missing fields"),
    ("POST", "/api/presentation", {**presentation(0), "condition": "xi"}, OTHER, None, 422,
     "unknown fields"),
    ("POST", "/api/record", {"field": "age", "value": "300"}, OTHER, None, 422,
     "not an answer"),
    ("POST", "/api/record", {"field": "age", "value": 22}, OTHER, None, 422,
     "not an answer"),
    ("POST", "/api/record", {"field": "handedness", "value": "left"}, OTHER, None, 409,
     "not asking for"),
    ("POST", "/api/revision", {"sheets": {}}, TOKEN, None, 409, "not now"),
    ("POST", "/api/break", {"trial": 0}, TOKEN, None, 409, "no break is due"),
    ("POST", "/api/finish", {}, TOKEN, None, 409, "not done"),
    ("POST", "/api/screen", {"refresh_hz": "fast", "width": 800, "height": 600,
                             "device_pixel_ratio": 1, "fullscreen": False, "user_agent": "x"},
     TOKEN, None, 422, "refresh_hz must be"),
    ("POST", "/api/screen", {"refresh_hz": 60, "width": 800, "height": 600,
                             "device_pixel_ratio": 1, "fullscreen": "no", "user_agent": "x"},
     TOKEN, None, 422, "fullscreen must be"),
    ("POST", "/api/screen", {"refresh_hz": 60, "width": 800, "height": 600,
                             "device_pixel_ratio": 1, "fullscreen": False,
                             "user_agent": "x" * 1001}, TOKEN, None, 422, "user_agent"),
    ("POST", "/api/start", {"participant": ""}, None, None, 422, "printable id"),
    ("POST", "/api/start", {"participant": "a\nb"}, None, None, 422, "printable id"),
    ("POST", "/api/start", {"participant": "x" * 201}, None, None, 422, "printable id"),
    ("POST", "/api/start", {"participant": "N1", "lang": "fr"}, None, None, 422,
     "lang must be one of ja, en"),
    ("POST", "/api/start", {"participant": "N1", "lang": ["en"]}, None, None, 422,
     "lang must be one of ja, en"),
    ("POST", "/api/start", {"participant": "H1"}, None, None, 409, "has a session already"),
    ("POST", "/api/start", {"participant": "H1", "token": "guess"}, None, None, 409,
     "has a session already"),
    ("POST", "/api/start", None, None, {"raw": b"{not json"}, 400, "not valid JSON"),
    ("POST", "/api/start", None, None, {"raw": b"\xff\xfe"}, 400, "not valid JSON"),
    ("POST", "/api/start", None, None, {"raw": b"{}", "Content-Type": "text/plain"}, 415,
     "application/json"),
    ("POST", "/api/start", None, None, {"raw": b"{" + b" " * 5000 + b"}"}, 413,
     "over the limit"),
    ("POST", "/api/sheet", None, TOKEN, {"raw": b"[" + b"0," * 20000 + b"0]"}, 413,
     "over the limit"),
    ("GET", "/api/sheet", None, TOKEN, None, 405, ""),
    ("GET", "/status", None, None, None, 403, "forbidden"),
    ("GET", "/status?secret=wrong", None, None, None, 403, "forbidden"),
    ("GET", "/../outside.txt", None, None, None, 404, ""),
    ("GET", "/%2e%2e/outside.txt", None, None, None, 404, ""),
    ("GET", "/..%2foutside.txt", None, None, None, 404, ""),
    ("GET", "/%2e%2e%2foutside.txt", None, None, None, 404, ""),
    ("GET", "/model.js/../../outside.txt", None, None, None, 404, ""),
    ("GET", "/%2e%2e/%2e%2e/%2e%2e/%2e%2e/etc/passwd", None, None, None, 404, ""),
    ("GET", "/nonexistent.js", None, None, None, 404, ""),
]


@pytest.fixture(scope="module")
def hostile_server(site, tmp_path_factory):
    """A server holding two participants: H1 at its first sheet (the token the table's
    cases use), H2 (another participant's token) at its record's first question."""
    database = tmp_path_factory.mktemp("hostile") / "web.db"
    server = Server(site, database)
    tokens = {name: server.post("start", {"participant": name})[1]["token"]
              for name in ("H1", "H2")}
    for field, value in (("age", "25"), ("sex", "male")):
        state = server.post("record", {"field": field, "value": value}, tokens["H1"])[1]
    server.post("presentation", presentation(state["step"]["trial"]), tokens["H1"])
    yield server, database, tokens
    server.stop()


@pytest.mark.parametrize("case", HOSTILE, ids=[f"{c[0]} {c[1]} {c[6] or c[5]}"[:80]
                                               for c in HOSTILE])
def test_hostile_requests_are_refused_and_store_nothing(hostile_server, case):
    server, database, tokens = hostile_server
    method, path, body, token, extra, status, words = case
    token = {TOKEN: tokens["H1"], OTHER: tokens["H2"]}.get(token, token)
    extra = dict(extra or {})
    raw = extra.pop("raw", None)
    before = stored(database)
    got, reply, headers = server.request(method, path, body, token, headers=extra, raw=raw)
    assert got == status, (got, reply)
    if words:
        assert words in (reply["error"] if isinstance(reply, dict) else reply), reply
    assert stored(database) == before
    assert OUTSIDE not in str(reply)
    assert "access-control-allow-origin" not in {h.lower() for h in headers}
    if path.startswith("/api/"):  # every refusal is logged with its reason
        assert f"refused {method} {path}" in server.log.getvalue() or got == 405
    # the server still answers, and serves the site
    assert server.request("GET", "/index.html")[0] == 200


def test_a_body_that_never_arrives_is_cut_off_and_the_server_goes_on(hostile_server):
    server, database, tokens = hostile_server
    before = stored(database)
    line, waited = _slow_request(server.port, 200, 10)
    assert line.endswith(b"408 Request Timeout") and waited < 10, (line, waited)
    assert stored(database) == before and "did not arrive within" in server.log.getvalue()
    assert server.request("GET", "/index.html")[0] == 200
    # and the status page with its secret lists the participants
    status, page, _ = server.request("GET", "/status?secret=s3cret")
    assert status == 200 and "H1" in page and "H2" in page


def test_many_participants_at_once_are_each_stored_once(site, tmp_path):
    server = Server(site, tmp_path / "many.db")
    latencies, failures = [], []

    def participant(k):
        try:
            complete(server, f"M{k}", seed=k, latencies=latencies)
        except Exception as error:  # noqa: BLE001 - collected, then asserted empty
            failures.append(repr(error))

    threads = [threading.Thread(target=participant, args=(k,)) for k in range(20)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=300)
    server.stop()
    assert failures == []
    tables = stored(tmp_path / "many.db")
    assert len(tables["sessions"]) == 20 and all(s[9] for s in tables["sessions"])
    assert len(tables["sheets"]) == 20 * 5 and len(tables["presentations"]) == 20 * 4
    singles = [a for a in tables["answers"] if a[3] == "single"]
    assert len(singles) == 20 * 4 * 19  # each item of each sheet once: nothing lost, none twice
    # and the paper's analysis runs on them as on a lab's
    done = run_clapview("analyze",
                           str(tmp_path / "many.db"), "--out", str(tmp_path / "report"),
                           "--lang", "en", "--json", timeout=300)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)[0]
    assert result["n_sheets"] == 20 * 4 and result["participant_record"]["modes"] == {"web": 20}
    assert "| web 20 |" in (tmp_path / "report" / "report.md").read_text()


def test_the_command_serves_the_site_and_stops_on_sigterm(site, tmp_path):
    import signal

    with socket.socket() as probe:  # a port free now (the command binds it itself)
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    process = subprocess.Popen([sys.executable, "-m", "clapview", "web", "serve", str(site),
                                "--data", str(tmp_path / "served.db"), "--port", str(port)],
                               stderr=subprocess.PIPE, text=True, preexec_fn=as_from_a_shell)
    try:
        line = process.stderr.readline()
        assert f"serving {site} on http://127.0.0.1:{port}/" in line and "secret=" in line
        secret = line.split("secret=")[1].split()[0]
        import urllib.request

        deadline = time.monotonic() + 30
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/index.html") as page:
                    assert page.status == 200 and b"clapview" in page.read()
                break
            except OSError:
                assert time.monotonic() < deadline
                time.sleep(0.1)
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/status?secret={secret}") as page:
            assert page.status == 200
    finally:
        process.send_signal(signal.SIGTERM)
        assert process.wait(timeout=30) == 0
    assert (tmp_path / "served.db").exists()


def test_a_port_in_use_is_refused_before_the_database_is_made(site, tmp_path):
    with socket.socket() as held:
        held.bind(("127.0.0.1", 0))
        held.listen()
        port = held.getsockname()[1]
        done = run_clapview("web", "serve", str(site),
                               "--data", str(tmp_path / "never.db"), "--port", str(port), timeout=60)
    assert done.returncode == 2 and len(done.stderr.splitlines()) == 1, done.stderr
    assert f"cannot listen on 127.0.0.1:{port}" in done.stderr and "in use" in done.stderr
    assert list(tmp_path.iterdir()) == []
