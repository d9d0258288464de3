"""The online edition's page in real headless Chromium (Debian's, software WebGL2 through
SwiftShader), driven by Playwright and served from loopback (issue 18): preview frames
against the GL renderer's snapshots, and the live page's frame timing."""

import csv
import functools
import json
import io
import http.server
import shutil
import threading

import numpy as np
import pytest
from helpers import run_clapview
from PIL import Image

from clapview import stimuli
from clapview.scene import BACKGROUND, StimulusScenes, project
from clapview.web import build

CHROMIUM_ARGS = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox"]
SIZE = (640, 512)


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """exp2's site, served over loopback for the module's tests; yields its base URL."""
    folder = tmp_path_factory.mktemp("site") / "exp2"
    build.build_site("exp2", folder, "en")
    yield from served(folder)


def served(folder):
    handler = functools.partial(_Quiet, directory=str(folder))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{server.server_address[1]}"
    server.shutdown()
    server.server_close()


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


@pytest.fixture(scope="module")
def browser():
    playwright_api = pytest.importorskip("playwright.sync_api",
                                         reason="Playwright is not installed (pip install "
                                                "'clapview[test]')")
    executable = shutil.which("chromium")
    if executable is None:
        pytest.skip("Chromium is not installed (Debian: apt-get install chromium)")
    with playwright_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=executable, args=CHROMIUM_ARGS)
        yield browser
        browser.close()


def open_page(browser, url, width=SIZE[0], height=SIZE[1], until="ready"):
    page = browser.new_page(viewport={"width": width, "height": height},
                            device_scale_factor=1)
    return show(page, url, until)


def show(page, url, until="ready"):
    """`url` in `page`, once its title says `until` (or an error)."""
    page.goto(url)
    page.wait_for_function(f"document.title === {until!r} || "
                           "document.title.startsWith('error')", timeout=120_000)
    assert page.title() == until, page.title()
    return page


@pytest.fixture(scope="module")
def preview_page(browser):
    """One page (SIZE, a device pixel a CSS pixel) that the previews are shown in one
    after another: a new page for each cost about 1.2 s more of CPU (its own renderer
    process and WebGL2 context)."""
    page = browser.new_page(viewport={"width": SIZE[0], "height": SIZE[1]},
                            device_scale_factor=1)
    yield page
    page.close()


def figure_mask(rgb):
    return np.abs(rgb.astype(int) - np.round(np.array(BACKGROUND) * 255)).sum(axis=2) > 30


def gl_frame(gl_context, conditions, time_s, motion=None):
    from clapview.render import gl

    renderer = gl.GLRenderer(gl_context, SIZE)
    renderer.render([StimulusScenes(stimuli.schedule_for(c, "medium", motion=motion))
                     .at([time_s])[0] for c in conditions])
    return renderer.read_rgb().copy()


@pytest.mark.parametrize("condition", ["i", "ii", "x"])
def test_preview_frames_match_the_gl_renderers_snapshots(site, preview_page, gl_context,
                                                         condition):
    for time_s in (0.0, 1.1, 3.3):
        page = show(preview_page, f"{site}/index.html?preview=1&condition={condition}"
                                  f"&magnitude=medium&time={time_s}&size=640x512")
        shot = np.asarray(Image.open(io.BytesIO(page.screenshot(
            clip={"x": 0, "y": 0, "width": SIZE[0], "height": SIZE[1]}))).convert("RGB"))
        wrists = page.evaluate("window.clapviewPreview.wrists_px")[0]
        snapshot = gl_frame(gl_context, [condition], time_s)
        web, local = figure_mask(shot), figure_mask(snapshot)
        iou = (web & local).sum() / (web | local).sum()
        assert iou >= 0.98, (condition, time_s, iou)
        # the wrists: where the page's model puts them, and what is drawn there
        state = StimulusScenes(stimuli.schedule_for(condition, "medium"))
        from clapview.model import motion

        expected, _ = project(state.at([time_s])[0].camera,
                              motion.motion_at(state.clap_schedule, [time_s]).pose.wrists[0],
                              *SIZE)
        assert np.abs(np.array(wrists) - expected).max() <= 1.0, (wrists, expected)
        for x, y in np.round(expected).astype(int):
            near = (slice(y - 1, y + 2), slice(x - 1, x + 2))
            assert np.abs(shot[near].astype(int) - snapshot[near].astype(int)).max() <= 24


@pytest.fixture(scope="module")
def motion_sites(tmp_path_factory):
    """Sites of a protocol showing each new motion (issue 19): {name: base URL}."""
    import contextlib

    urls, stack = {}, contextlib.ExitStack()
    for name in ("wave", "drum", "nod"):
        folder = tmp_path_factory.mktemp("motion")
        (folder / "p.toml").write_text(
            f'name = "{name}s"\nexperiment = 1\npresentation_s = 2\nblind = true\n'
            f'order = "paper"\nmagnitudes = ["medium"]\nconditions = ["ii", "x"]\n'
            f'revision = false\nmotion = "{name}"\n')
        build.build_site(str(folder / "p.toml"), folder / "site", "en")
        urls[name] = stack.enter_context(contextlib.contextmanager(served)(folder / "site"))
    with stack:
        yield urls


@pytest.mark.parametrize("name", ["wave", "drum", "nod"])
def test_a_motions_preview_matches_the_gl_renderer(motion_sites, preview_page, gl_context,
                                                   name):
    from clapview import motion_library

    moving = motion_library.load(name)
    for phase in (0.25, 0.5):
        time_s = phase * moving.mean_period_s
        page = show(preview_page, f"{motion_sites[name]}/index.html?preview=1&condition=ii"
                                  f"&magnitude=medium&time={time_s}&size=640x512")
        shot = np.asarray(Image.open(io.BytesIO(page.screenshot(
            clip={"x": 0, "y": 0, "width": SIZE[0], "height": SIZE[1]}))).convert("RGB"))
        snapshot = gl_frame(gl_context, ["ii"], time_s, moving)
        web, local = figure_mask(shot), figure_mask(snapshot)
        iou = (web & local).sum() / (web | local).sum()
        assert iou >= 0.98, (name, phase, iou)


def test_a_2x2_preview_draws_four_views(site, preview_page, gl_context):
    page = show(preview_page, f"{site}/index.html?preview=1&quad=i,ii,iii,x&time=2.0"
                              "&size=640x512")
    shot = np.asarray(Image.open(io.BytesIO(page.screenshot(
        clip={"x": 0, "y": 0, "width": SIZE[0], "height": SIZE[1]}))).convert("RGB"))
    snapshot = gl_frame(gl_context, ["i", "ii", "iii", "x"], 2.0)
    web, local = figure_mask(shot), figure_mask(snapshot)
    assert (web & local).sum() / (web | local).sum() >= 0.98
    for rows in (slice(0, 256), slice(256, 512)):
        for columns in (slice(0, 320), slice(320, 640)):
            assert web[rows, columns].mean() > 0.05  # a figure in every quadrant


def test_the_live_page_logs_every_frames_timing(site, browser):
    page = open_page(browser, f"{site}/index.html?live=1&condition=ii&duration=1.5",
                     until="done")
    live = page.evaluate("window.clapviewLive")
    page.close()
    assert live["frames"] >= 2 and len(live["intervals_ms"]) == live["frames"] - 1
    # the 1.5 s it lasts, whatever frame rate a busy machine gives it: the last interval ends
    # at the refresh it stopped at
    assert sum(live["intervals_ms"]) >= 1500 - 1e-3, live["intervals_ms"]
    # the refresh estimate: the median interval (load slows it, so no floor is asserted)
    gaps = sorted(live["intervals_ms"])
    assert live["refresh_ms"] == gaps[len(gaps) // 2] and live["interval_ms_sd"] >= 0
    assert live["refresh_hz"] == pytest.approx(1000 / live["refresh_ms"])
    assert live["refresh_hz"] <= 500
    threshold = 1.2 * live["refresh_ms"]  # PsychoPy's rule, as the local player counts
    assert live["dropped_frames"] == sum(g > threshold for g in live["intervals_ms"])
    assert (live["width"], live["height"]) == SIZE and live["device_pixel_ratio"] == 1


def test_a_bad_preview_says_so_in_the_title(site, preview_page):
    show(preview_page, f"{site}/index.html?preview=1&condition=xi&time=1",
         until="error: no condition xi at magnitude medium")


@pytest.fixture
def served_site(tmp_path):
    """exp2's site behind `clapview web serve` (a real uvicorn on loopback), and its
    database."""
    from web_client import Server

    folder = tmp_path / "site"
    build.build_site("exp2", folder, "en")
    server = Server(folder, tmp_path / "web.db")
    yield f"http://127.0.0.1:{server.port}", tmp_path / "web.db", server
    server.stop()


def _sheets(page, count):
    """Answer `count` sheets by keyboard as they come (every row, then Enter)."""
    for _ in range(count):
        page.wait_for_selector(".clapview-sheet", timeout=120_000)
        for i in range(19):
            page.keyboard.press("12345"[i % 5])
        page.keyboard.press("Enter")
        page.wait_for_selector(".clapview-sheet", state="detached", timeout=120_000)


def answer_record(page, age, sex):
    """Start, then the record: an age out of range first (asked again), then `age`, `sex`."""
    page.get_by_role("button", name="Start").click()
    page.locator("input.clapview-number").fill("230")
    page.get_by_role("button", name="Next").click()
    page.wait_for_selector("text=Please give a whole number from 16 to 120")
    page.locator("input.clapview-number").fill(age)
    page.get_by_role("button", name="Next").click()
    page.get_by_role("button", name=sex, exact=True).click()


def test_a_participant_completes_experiment_2_in_the_browser_and_resumes(browser,
                                                                       served_site):
    import sqlite3
    import subprocess
    import sys

    from web_client import complete

    base, database, server = served_site
    # a small window: the stimulus canvas is the viewport, SwiftShader's cost its pixels
    context = browser.new_context(viewport={"width": 480, "height": 400})
    page = context.new_page()
    page.goto(f"{base}/index.html?participant=B1&speed=180")  # 0.5 s presentations
    answer_record(page, "23", "Female")
    page.wait_for_selector(".clapview-sheet", timeout=120_000)
    page.set_viewport_size({"width": 360, "height": 740})  # a phone's width: no sideways scroll
    assert page.evaluate("document.documentElement.scrollWidth") <= 360
    assert page.locator(".clapview-row input").count() == 19 * 5
    page.screenshot(path=str(database.parent / "phone.png"))
    page.set_viewport_size({"width": 480, "height": 400})
    _sheets(page, 2)
    page.close()  # the page closed after the second sheet
    with sqlite3.connect(database) as connection:
        assert connection.execute("SELECT COUNT(*) FROM sheets").fetchone()[0] == 2
    page = context.new_page()  # and opened again: its token is in the browser's storage
    page.goto(f"{base}/index.html?participant=B1&speed=180")
    page.get_by_role("button", name="Start").click()
    _sheets(page, 2)
    page.wait_for_selector(".clapview-finish", timeout=120_000)
    page.get_by_role("button", name="Sheet 2").click()
    page.keyboard.press("2")  # the first row of the second sheet revised: +2 to +1
    page.get_by_role("button", name="Next").click()
    page.get_by_role("button", name="Finish").click()
    page.wait_for_function("document.title === 'finished'", timeout=120_000)
    assert "Thank you for taking part." in page.inner_text("body")  # and it stays
    context.close()
    with sqlite3.connect(database) as connection:
        sheets = connection.execute("SELECT trial, phase FROM sheets ORDER BY trial").fetchall()
        singles = connection.execute("SELECT trial, item, COUNT(*) FROM answers WHERE "
                                     "phase = 'single' GROUP BY trial, item").fetchall()
        shown = connection.execute("SELECT trial, frames, frame_log FROM presentations WHERE "
                                   "finished_at IS NOT NULL ORDER BY trial").fetchall()
        finished = connection.execute("SELECT finished_at, mode FROM sessions").fetchone()
        record = connection.execute("SELECT field, value FROM participant_fields ORDER BY "
                                    "field").fetchall()
        plan = json.loads(connection.execute("SELECT plan FROM sessions").fetchone()[0])
        revised = connection.execute("SELECT trial, item, score FROM answers WHERE phase = "
                                     "'revised'").fetchall()
    assert sorted(sheets) == [(-1, "revised"), (0, "single"), (1, "single"), (2, "single"),
                              (3, "single")]
    assert len(singles) == 4 * 19 and {n for *_, n in singles} == {1}  # each answer once
    assert [t for t, _, _ in shown] == [0, 1, 2, 3]
    for _, frames, log in shown:  # every presentation's frame intervals, kept
        rows = list(csv.DictReader(open(log)))
        intervals = [float(row["interval_ms"]) for row in rows[1:]]
        assert frames >= 2 and len(rows) == frames
        # the 0.5 s it lasts, whatever frame rate a busy machine gives it: the last interval
        # ends at the refresh it ended at
        assert sum(intervals) >= 500 - 1e-3, intervals
    assert finished[0] is not None and finished[1] == "web"
    assert record == [("age", "23"), ("sex", "female")]
    second = [k for k, (_, c) in enumerate(plan["trials"]) if c == plan["quad"][1]][0]
    assert revised == [(second, 1, 1)]  # only what changed is stored as revised
    # nine more (through the API, as fast) and the paper's analysis runs on all ten
    for k in range(9):
        complete(server, f"A{k}", seed=k)
    done = run_clapview("analyze", str(database), "--json", timeout=300)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)[0]["n_sheets"] == 40


def _protocol_site(tmp_path, extra):
    """A one-condition protocol's site with `extra` TOML lines, behind web serve."""
    from web_client import Server

    toml = tmp_path / "screen.toml"
    toml.write_text('name = "screen"\nexperiment = 1\npresentation_s = 90\nblind = true\n'
                    'order = "paper"\nmagnitudes = ["medium"]\nconditions = ["ii"]\n'
                    'revision = false\n' + extra)
    build.build_site(str(toml), tmp_path / "site", "en")
    return Server(tmp_path / "site", tmp_path / "web.db")


def test_a_screen_slower_than_the_protocol_needs_is_refused_before_anything_is_shown(
        browser, tmp_path):
    import sqlite3

    server = _protocol_site(tmp_path, "min_refresh_hz = 500\n")
    try:
        page = browser.new_page(viewport={"width": 800, "height": 640})
        page.goto(f"http://127.0.0.1:{server.port}/index.html?participant=S1")
        page.get_by_role("button", name="Start").click()
        page.wait_for_function("document.title.startsWith('error')", timeout=60_000)
        assert "needs a screen refreshing at 500 Hz or faster" in page.inner_text("body")
        page.close()
    finally:
        server.stop()
    with sqlite3.connect(tmp_path / "web.db") as connection:
        assert connection.execute("SELECT COUNT(*) FROM presentations").fetchone()[0] == 0
        assert connection.execute("SELECT COUNT(*) FROM runs").fetchone()[0] == 0


def test_a_fullscreen_protocol_is_presented_full_screen_and_its_screen_kept(browser, tmp_path):
    import sqlite3

    server = _protocol_site(tmp_path, "fullscreen = true\n")
    try:
        page = browser.new_page(viewport={"width": 800, "height": 640})
        page.goto(f"http://127.0.0.1:{server.port}/index.html?participant=F1&speed=180")
        page.get_by_role("button", name="Start").click()
        page.locator("input.clapview-number").fill("30")
        page.keyboard.press("Enter")
        page.get_by_role("button", name="Male", exact=True).click()
        page.wait_for_selector(".clapview-sheet", timeout=120_000)
        assert page.evaluate("Boolean(document.fullscreenElement)")
        page.close()
    finally:
        server.stop()
    with sqlite3.connect(tmp_path / "web.db") as connection:
        (options,) = connection.execute("SELECT options FROM runs").fetchone()
        shown = connection.execute("SELECT interrupted, finished_at IS NOT NULL FROM "
                                   "presentations").fetchall()
    screen = json.loads(options)
    assert screen["mode"] == "web" and screen["fullscreen"] is True
    assert 10 <= screen["refresh_hz"] <= 500 and screen["user_agent"]
    assert shown == [(0, 1)]  # seen whole, in full screen
