"""The online edition on JATOS (issue 18): the study archive `web build --jatos` writes, the
page's own steps under jatos.js (in real headless Chromium, against a stand-in for JATOS's
jatos.js that keeps the appended result data as JATOS does), and `clapview web import` of
the results export: every step once, all or nothing."""

import contextlib
import csv
import functools
import hashlib
import http.server
import json
import sqlite3
import threading
import zipfile

import pytest
from helpers import run_clapview
from test_web_page import _Quiet, _sheets, answer_record, browser  # noqa: F401 (a fixture)

from clapview.experiment import protocol as protocols
from clapview.web import build, jatos

# experiment 2 with what a lab adds: a practice presentation, a break after every second
# trial, the participant record (the standard fields)
PROTOCOL = ('name = "jatos2"\nexperiment = 2\npresentation_s = 90\nblind = true\n'
            'order = "random"\nmagnitudes = ["medium"]\nconditions = ["i", "ii", "iii", "x"]\n'
            'revision = true\npractice = "v"\nbreak_every = 2\nbreak_s = 1\n')

# JATOS's jatos.js as far as the page uses it (its documented API: onLoad, studyResultId,
# urlQueryParameters, appendResultData returning a promise, endStudy); the appended data is
# kept in localStorage, so that it outlives the page as it does on a JATOS server
FAKE_JATOS = """
window.jatos = {
  studyResultId: 7, componentResultId: 9, workerId: 3,
  urlQueryParameters: Object.fromEntries(new URLSearchParams(location.search)),
  onLoad(callback) { setTimeout(callback, 0); },
  appendResultData(text) {
    localStorage.setItem("jatos-data", (localStorage.getItem("jatos-data") || "") + text);
    return Promise.resolve();
  },
  endStudy(successful, message) { localStorage.setItem("jatos-ended", String(successful)); },
};
"""


@pytest.fixture(scope="module")
def jatos_site(tmp_path_factory):
    folder = tmp_path_factory.mktemp("jatos")
    (folder / "jatos2.toml").write_text(PROTOCOL)
    build.build_site(str(folder / "jatos2.toml"), folder / "site", "en", jatos=True)
    return folder


def test_the_study_archive_is_one_assets_folder_and_its_description(jatos_site, tmp_path):
    site = jatos_site / "site"
    archive = zipfile.ZipFile(site / "jatos2.jzip")
    names = archive.namelist()
    assert "clapview_jatos2.jas" in names
    assets = sorted(n.split("/", 1)[1] for n in names if n.startswith("clapview_jatos2/"))
    on_disk = sorted(str(p.relative_to(site)) for p in site.rglob("*")
                     if p.is_file() and p.suffix != ".jzip")
    assert assets == on_disk  # the site whole, less the archive itself
    assert len(names) == len(assets) + 1  # nothing else: one folder and the .jas (JATOS)
    for name in assets:
        assert archive.read(f"clapview_jatos2/{name}") == (site / name).read_bytes()
    study = json.loads(archive.read("clapview_jatos2.jas"))
    assert study["version"] == "3" and study["data"]["dirName"] == "clapview_jatos2"
    (component,) = study["data"]["componentList"]
    assert component["htmlFilePath"] == "jatos.html" and component["reloadable"]
    page = (site / "jatos.html").read_text()
    assert page.index('<script src="jatos.js">') < page.index("vendor/jspsych")
    # built again: the same bytes (so the same ids: JATOS updates its study, no second one)
    build.build_site(str(jatos_site / "jatos2.toml"), tmp_path / "again", "en", jatos=True)
    assert (tmp_path / "again" / "jatos2.jzip").read_bytes() == \
        (site / "jatos2.jzip").read_bytes()


def test_a_browser_plan_is_accepted_only_where_the_protocol_could_have_made_it():
    proto = protocols.parse(PROTOCOL, "jatos2")
    made = protocols.plan(proto, 5)
    trials = [[t.index, t.magnitude, t.condition] for t in made.trials]
    assert protocols.plan_from(proto, trials, list(made.quad), 0) == made
    bad = [
        (trials[:3], list(made.quad), 0, "must list 4 trials"),
        ([trials[0], trials[0], trials[2], trials[3]], list(made.quad), 0, "each condition"),
        ([[i, "large", c] for i, _, c in trials], list(made.quad), 0, "medium magnitude"),
        ([[i + 1, m, c] for i, m, c in trials], list(made.quad), 0, "numbered"),
        (trials, list(made.quad)[:3], 0, "2x2"),
        (trials, list(made.quad), 1, "row must be 0..0"),
        (trials, list(made.quad), True, "row must be"),
    ]
    for plan_trials, quad, row, words in bad:
        with pytest.raises(ValueError, match=words):
            protocols.plan_from(proto, plan_trials, quad, row)
    paper = protocols.parse(PROTOCOL.replace('"random"', '"paper"'), "p")
    shuffled = [[0, "medium", "ii"], [1, "medium", "i"], [2, "medium", "iii"],
                [3, "medium", "x"]]
    with pytest.raises(ValueError, match="table order"):
        protocols.plan_from(paper, shuffled, ["i", "ii", "iii", "x"], 0)


def served(folder):
    handler = functools.partial(_Quiet, directory=str(folder))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server


def results_archive(path, data, study_result=7, component_result=9):
    """A JATOS results archive as JATOS exports it: study_result_N/comp-result_M/data.txt
    and metadata.json."""
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr(f"study_result_{study_result}/comp-result_{component_result}/"
                         "data.txt", data)
        archive.writestr("metadata.json", json.dumps({"data": [{"studyResults": [
            {"id": study_result, "componentResults": [{"id": component_result}]}]}]}))
    return path


def stored(database):
    with contextlib.closing(sqlite3.connect(f"file:{database}?mode=ro", uri=True)) as db:
        return {table: db.execute(f"SELECT * FROM {table} ORDER BY 1").fetchall()
                for table in ("sessions", "presentations", "sheets", "answers",
                              "participant_fields")}


def test_a_participant_on_jatos_completes_and_the_export_imports_once(jatos_site, browser,
                                                                      tmp_path):
    server = served(jatos_site / "site")
    try:
        # a small window (the canvas is the viewport: SwiftShader's cost is its pixels)
        context = browser.new_context(viewport={"width": 480, "height": 400})
        context.route("**/jatos.js", lambda route: route.fulfill(
            body=FAKE_JATOS, content_type="application/javascript"))
        url = f"http://127.0.0.1:{server.server_address[1]}/jatos.html?PROLIFIC_PID=P7&speed=180"
        page = context.new_page()
        page.goto(url)
        answer_record(page, "31", "Other")
        _sheets(page, 2)  # the practice's, then the first trial's
        page.close()  # closed there: reloaded, it resumes at the second trial
        page = context.new_page()
        page.goto(url)
        page.get_by_role("button", name="Start").click()
        _sheets(page, 1)
        page.get_by_role("button", name="Next").click(timeout=60_000)  # the break's end
        _sheets(page, 2)
        page.wait_for_selector(".clapview-finish", timeout=120_000)
        page.set_viewport_size({"width": 360, "height": 740})  # the 2x2 on a phone's width
        page.get_by_role("button", name="Sheet 3").click()
        page.keyboard.press("5")  # the third sheet's first row revised
        close = page.get_by_role("button", name="Next")
        close.scroll_into_view_if_needed()  # the open sheet scrolls to its Next
        assert close.is_visible() and page.evaluate(
            "document.documentElement.scrollWidth") <= 360
        page.screenshot(path=str(tmp_path / "revision-phone.png"))
        close.click()
        assert page.get_by_role("button", name="Finish").is_visible()
        page.get_by_role("button", name="Finish").click()
        page.wait_for_function("document.title === 'finished'", timeout=120_000)
        data = page.evaluate("localStorage.getItem('jatos-data')")
        assert page.evaluate("localStorage.getItem('jatos-ended')") == "true"
        context.close()
    finally:
        server.shutdown()
        server.server_close()
    lines = [json.loads(line) for line in data.splitlines()]
    kinds = [line["kind"] for line in lines]
    assert kinds[0] == "start" and kinds[-1] == "finish"
    assert kinds.count("sheet") == 5 and kinds.count("break") == 1  # before trial 2
    assert {line["participant"] for line in lines} == {"P7"}
    # other components' lines beside clapview's are passed over
    export = results_archive(tmp_path / "results.jrzip",
                             '{"consent": true}\nnot json\n' + data)
    database = tmp_path / "web.db"
    done = run_clapview("web", "import", str(export), "--data", str(database))
    assert done.returncode == 0, done.stderr
    assert "1 participants" in done.stdout and "(1 finished)" in done.stdout
    tables = stored(database)
    (session,) = tables["sessions"]
    assert session[1] == "P7" and session[-1] == "web" and session[9] is not None
    plan = json.loads(session[6])
    assert sorted(c for _, c in plan["trials"]) == ["i", "ii", "iii", "x"]
    sheets = sorted((trial, phase) for _, trial, phase, *_ in tables["sheets"])
    assert sheets == [(-2, "single"), (-1, "revised"), (0, "single"), (1, "single"),
                      (2, "break"), (2, "single"), (3, "single")]
    singles = [a for a in tables["answers"] if a[3] == "single"]
    assert len(singles) == 5 * 19 and len({(a[2], a[4]) for a in singles}) == 5 * 19
    assert [(f[1], f[2]) for f in sorted(tables["participant_fields"])] == \
        [("age", "31"), ("sex", "other")]
    presented = [p for p in tables["presentations"] if p[4] is not None]
    assert sorted(p[2] for p in presented) == [-2, 0, 1, 2, 3]
    revised = [(a[2], a[4], a[5]) for a in tables["answers"] if a[3] == "revised"]
    third = [k for k, (_, c) in enumerate(plan["trials"]) if c == plan["quad"][2]][0]
    assert revised == [(third, 1, -2)]
    # imported again: nothing new
    again = run_clapview("web", "import", str(export), "--data", str(database))
    assert again.returncode == 0 and "0 steps stored" in again.stdout, again.stdout
    assert stored(database) == tables
    # the tidy CSV treats them like the server's participants
    out = tmp_path / "ratings.csv"
    assert run_clapview("experiment", "export", str(database), "--out", str(out)).returncode == 0
    rows = list(csv.DictReader(open(out)))
    assert len([r for r in rows if r["phase"] == "single"]) == 4 * 19  # the practice is not
    assert {r["mode"] for r in rows} == {"web"}
    # an export whose lines were changed (a score out of range) is refused whole
    tampered = results_archive(tmp_path / "tampered.zip",
                               data.replace('"1":2', '"1":7', 1).replace("P7", "P8"))
    before = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in tmp_path.iterdir()
              if p.is_file()}
    refused = run_clapview("web", "import", str(tampered), "--data", str(database))
    assert refused.returncode == 2 and len(refused.stderr.splitlines()) == 1, refused.stderr
    assert "P8" in refused.stderr and "nothing was imported" in refused.stderr
    assert {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in tmp_path.iterdir()
            if p.is_file()} == before  # every file as it was, nothing beside them
    # the folder JATOS's archive unpacks to, and the data-only text file, import alike
    unpacked = tmp_path / "unpacked"
    zipfile.ZipFile(export).extractall(unpacked)
    (tmp_path / "data.txt").write_text(data)
    for source in (unpacked, tmp_path / "data.txt"):
        fresh = tmp_path / f"{source.name}.db"
        done = run_clapview("web", "import", str(source), "--data", str(fresh))
        assert done.returncode == 0, done.stderr
        # the same answers (answered_at is when a line was imported)
        assert [a[:6] for a in stored(fresh)["answers"]] == \
            [a[:6] for a in tables["answers"]]
