"""A rating session in one window (SPEC section 9): instructions, then per animation the
presentation and the rating sheet, then (experiment 2) the 2x2 revision phase.

Every answer is committed to the database the moment it is given; a session started
again with the same participant goes on at the first unfinished step, and a presentation
cut short is shown again in full (the cut one is marked interrupted). The sheet is Dear
ImGui (imgui-bundle) over the same glfw window and GL context as the renderer.
"""

import json
import os
import random
import time
from dataclasses import dataclass
from pathlib import Path

from clapview import defaults, stimuli
from clapview.apps import pacing
from clapview.apps.presentation import FrameLog, FrameLoop, fit_to_window, measure_refresh
from clapview.errors import ClapviewError, FileSystemError, error_line
from clapview.experiment import protocol as protocols
from clapview.experiment import runs
from clapview.files import make_folder
from clapview.experiment import sheet
from clapview.experiment.storage import REVISION_TRIAL, Database, check_writable
from clapview.scene import StimulusScenes

JAPANESE_FONT_PACKAGE = "fonts-ipafont-gothic"


FONT_DIRS = ("/usr/share/fonts", "/usr/local/share/fonts", "~/.local/share/fonts", "~/.fonts")
JAPANESE_FONTS = ("ipag.ttf", "ipagp.ttf", "fonts-japanese-gothic.ttf", "NotoSansCJK-Regular.ttc",
                  "NotoSansCJKjp-Regular.otf", "NotoSansJP-Regular.otf")


def japanese_font():
    """A Japanese font file: the first of JAPANESE_FONTS (IPA Gothic first, as the paper's
    era would have it) under the font folders, or those in $CLAPVIEW_FONT_DIRS."""
    folders = os.environ.get("CLAPVIEW_FONT_DIRS")
    folders = folders.split(os.pathsep) if folders else FONT_DIRS
    found = {}
    for folder in folders:
        for path in Path(folder).expanduser().rglob("*"):
            if path.name in JAPANESE_FONTS and path.is_file():
                found.setdefault(path.name, path)
    for name in JAPANESE_FONTS:
        if name in found:
            return str(found[name])
    raise ClapviewError("no Japanese font found: install one (Debian: apt-get install "
                        f"{JAPANESE_FONT_PACKAGE}), or use --lang en")


@dataclass
class SessionOptions:
    protocol: str
    participant: str
    database: str
    simulate: int | None = None
    speed: float = 1.0
    lang: str = "ja"
    force_new_session: bool = False
    seed: int | None = None
    size: tuple = defaults.SIZE
    fullscreen: bool = False
    monitor: int = 0
    refresh_hz: float = defaults.REFRESH_HZ
    force: bool = False
    take_over: bool = False  # a session held by a run on another host (that machine down)


class SimulatedParticipant:
    """Seeded answers, one every few frames, through the same path as a real participant's.

    Scores and answering order depend only on (seed, trial, item), so a resumed simulated
    session gives the same answers and skips those already stored."""

    def __init__(self, seed):
        self.seed = seed
        self.wait = 0

    def score(self, trial, item, phase="single"):
        return random.Random(f"{self.seed}:{trial}:{item}:{phase}").choice(sheet.SCORES)

    def order(self, trial):
        items = list(sheet.ITEM_NUMBERS)
        random.Random(f"{self.seed}:{trial}:order").shuffle(items)
        return items

    def revisions(self):
        """(trial, item, new score) for a few items of the four sheets."""
        rng = random.Random(f"{self.seed}:revisions")
        return [(rng.randrange(4), rng.choice(sheet.ITEM_NUMBERS), rng.choice(sheet.SCORES))
                for _ in range(6)]

    def ready(self):
        """True every third frame: answers come at a pace a window can show."""
        self.wait = (self.wait + 1) % 3
        return self.wait == 0


class SheetUI:
    """The rating sheet and the other screens, drawn with Dear ImGui."""

    def __init__(self, window, lang):
        from imgui_bundle import imgui
        from imgui_bundle.python_backends.glfw_backend import GlfwRenderer

        self.imgui = imgui
        self.lang = lang
        self.text = sheet.TEXT[lang]
        imgui.create_context()
        io = imgui.get_io()
        io.set_ini_filename("")
        # the sheet reads its keys itself; ImGui's keyboard navigation would let Enter
        # tick whichever point had focus
        io.config_flags &= ~imgui.ConfigFlags_.nav_enable_keyboard.value
        font_file = japanese_font() if lang == "ja" else None
        # ImGui's own font (13 px) drawn larger for English; the Japanese one at 24 px
        self.font = io.fonts.add_font_from_file_ttf(font_file, 24.0) if font_file else None
        self.largest_px = 24.0 if font_file else 20.0
        self.font_px = self.largest_px
        self.eager_frames = 0
        self.renderer = GlfwRenderer(window.handle)
        self.window = window
        self.row = 0
        # Where each point and the Next button are on screen, written to this JSON file
        # when the layout changes: lets tests aim real mouse clicks (X events) at them.
        self.layout_file = os.environ.get("CLAPVIEW_LAYOUT_FILE")
        self._layout, self._written_layout = {}, None

    def _place(self, name):
        if self.layout_file:
            low, high = self.imgui.get_item_rect_min(), self.imgui.get_item_rect_max()
            self._layout[name] = [(low.x + high.x) / 2, (low.y + high.y) / 2]

    def _write_layout(self):
        if self.layout_file and self._layout != self._written_layout:
            Path(self.layout_file).write_text(json.dumps(self._layout))
            self._written_layout = dict(self._layout)

    # an idle screen waits for events this long at most (the goodbye screen's clock, a
    # window closed, still get looked at), and draws a few frames after each event: ImGui
    # spreads a press and its release over two frames
    IDLE_WAIT_S = 0.5
    FRAMES_AFTER_EVENT = 4

    def frame(self, draw, wait=False):
        """One GUI frame over what the GL renderer drew; returns what `draw` returns.
        `wait`: a screen that changes only with input (a sheet, a message) waits for an
        event first instead of being drawn as fast as the machine allows."""
        imgui = self.imgui
        self._layout = {}
        if wait and self.eager_frames == 0:
            if self.window.wait(self.IDLE_WAIT_S):
                self.eager_frames = self.FRAMES_AFTER_EVENT
        else:
            self.window.glfw.poll_events()
            self.eager_frames = max(self.eager_frames - 1, 0)
        self.renderer.process_inputs()
        imgui.new_frame()
        imgui.push_font(self.font, self.font_px)
        result = draw()
        imgui.pop_font()
        imgui.render()
        self.renderer.render(imgui.get_draw_data())
        return result

    def _full_window(self, name, size=None, position=None):
        imgui = self.imgui
        width, height = self.window.framebuffer_size
        imgui.set_next_window_pos(imgui.ImVec2(*(position or (0, 0))))
        imgui.set_next_window_size(imgui.ImVec2(*(size or (width, height))))
        flags = (imgui.WindowFlags_.no_decoration | imgui.WindowFlags_.no_move
                 | imgui.WindowFlags_.no_saved_settings)
        imgui.begin(name, None, flags)

    def message(self, text, button):
        """A screen of text and one button (or Enter); True when pressed."""
        imgui = self.imgui
        self._full_window("message")
        imgui.dummy(imgui.ImVec2(0, 80))
        imgui.text_wrapped(text)
        imgui.dummy(imgui.ImVec2(0, 40))
        pressed = imgui.button(button) or imgui.is_key_pressed(imgui.Key.enter)
        self._place("button")
        imgui.end()
        self._write_layout()
        return pressed

    def rating_sheet(self, answers, title=None, allow_next=True, size=None, position=None):
        """Draw the 19 rows; returns (item, score) given this frame or "next" or None.

        Mouse: click a point. Keyboard: up/down choose the row, 1-5 or left/right choose
        the point (1 is the left adjective, +2), Enter goes on once every row is answered.
        """
        imgui = self.imgui
        self._full_window("sheet", size, position)
        given = None
        if title:
            imgui.text(title)
        if imgui.is_key_pressed(imgui.Key.down_arrow):
            self.row = min(self.row + 1, len(sheet.ITEMS) - 1)
        if imgui.is_key_pressed(imgui.Key.up_arrow):
            self.row = max(self.row - 1, 0)
        for number_key, score in zip((imgui.Key._1, imgui.Key._2, imgui.Key._3,
                                      imgui.Key._4, imgui.Key._5), sheet.SCORES):
            if imgui.is_key_pressed(number_key):
                given = (self.row + 1, score)
        current = answers.get(self.row + 1)
        for key, step in ((imgui.Key.left_arrow, -1), (imgui.Key.right_arrow, 1)):
            if imgui.is_key_pressed(key):
                position_now = sheet.SCORES.index(current) if current is not None else 2
                moved = min(max(position_now + step, 0), len(sheet.SCORES) - 1)
                given = (self.row + 1, sheet.SCORES[moved])
        if imgui.begin_table("items", 7, imgui.TableFlags_.row_bg):
            imgui.table_setup_column("##left", imgui.TableColumnFlags_.width_stretch)
            for score in sheet.SCORES:
                imgui.table_setup_column(f"{score:+d}" if score else "0",
                                         imgui.TableColumnFlags_.width_fixed)
            imgui.table_setup_column("##right", imgui.TableColumnFlags_.width_stretch)
            imgui.table_headers_row()
            for item in sheet.ITEM_NUMBERS:
                left, right = sheet.labels(item, self.lang)
                imgui.table_next_row()
                if item - 1 == self.row:
                    imgui.table_set_bg_color(imgui.TableBgTarget_.row_bg1,
                                             imgui.get_color_u32(imgui.Col_.header_hovered))
                imgui.table_next_column()
                imgui.align_text_to_frame_padding()  # on the points' line, not above it
                imgui.text(left)
                for score in sheet.SCORES:
                    imgui.table_next_column()
                    if imgui.radio_button(f"##{item}:{score}", answers.get(item) == score):
                        given = (item, score)
                        self.row = item - 1
                    self._place(f"{item}:{score}")
                imgui.table_next_column()
                imgui.align_text_to_frame_padding()
                imgui.text(right)
            imgui.end_table()
        complete = all(item in answers for item in sheet.ITEM_NUMBERS)
        if allow_next:
            if not complete:
                imgui.text_disabled(self.text["unanswered"])
            imgui.begin_disabled(not complete)
            if (imgui.button(self.text["next"]) or imgui.is_key_pressed(imgui.Key.enter)) \
                    and complete and given is None:
                given = "next"
            self._place("next")
            imgui.end_disabled()
        self._fit(imgui.get_cursor_pos_y() + imgui.get_style().window_padding.y,
                  imgui.get_window_height())
        imgui.end()
        self._write_layout()
        return given

    SMALLEST_PX = 11.0  # below this the sheet would be hard to read: it scrolls instead

    def _fit(self, used, available):
        """Text size for the next frame: the largest (up to largest_px) at which the whole
        sheet, row 19 and Next included, fits the window's height. The rows' height grows
        with the text and a padding that does not, so it takes a few frames to settle."""
        if used > available:
            wanted = self.font_px * available / used
        elif used < 0.92 * available and self.font_px < self.largest_px:
            wanted = self.font_px * min(available / used, 1.1)
        else:
            return
        fitted = float(max(self.SMALLEST_PX, min(self.largest_px, int(wanted))))
        if fitted != self.font_px:
            self.font_px = fitted
            self.eager_frames = self.FRAMES_AFTER_EVENT  # settle before waiting again

    def close(self):
        self.renderer.shutdown()
        self.imgui.destroy_context()


def run(options):
    """Run (or resume) one session; returns the number of answers stored in it."""
    from clapview.apps.window import Window, require_display
    from clapview.render import gl
    from clapview.render.context import create_context

    if options.speed <= 0:
        raise ClapviewError(f"--speed must be positive, got {options.speed:g}")
    if options.speed != 1.0 and options.simulate is None:
        raise ClapviewError("--speed is for simulated participants only (--simulate SEED)")
    if options.lang not in sheet.TEXT:
        raise ClapviewError(f"--lang is ja or en, not {options.lang!r}")
    proto = protocols.load(options.protocol)
    if Path(options.protocol).exists() and Path(options.database).exists() and \
            os.path.samefile(options.protocol, options.database):
        raise ClapviewError(f"--data {options.database} is the protocol file: the ratings "
                            "need a database of their own")
    if options.lang == "ja":
        japanese_font()  # a missing font is refused before anything opens
    check_writable(options.database)
    require_display("experiment run")  # before the database is made
    if not Path(options.database).exists():  # a new one: room for the whole session first
        runs.check_room(options.database, runs.bytes_needed(proto, 0, options.speed,
                                                            options.refresh_hz))
    db = Database(options.database)
    run_id, how = None, "stopped"
    try:
        session_id, run_id = runs.open_run(db, proto, options, run_record(options, proto))
        runs.check_room(options.database, runs.bytes_needed(
            proto, runs.trials_done(db, session_id), options.speed, options.refresh_hz))
        info = db.session(session_id)
        views = {(t.magnitude, t.condition): StimulusScenes(stimuli.schedule_for(t.condition,
                                                                               t.magnitude))
                 for t in info["plan"].trials}
        title = "clapview" if proto.blind else f"clapview - {proto.name} {options.participant}"
        with Window(title, options.size, options.fullscreen, options.monitor,
                    options.refresh_hz, options.force, command="experiment run") as window:
            window.on_display_lost(lambda: _display_lost(db, session_id, run_id))
            ctx = create_context(window=True)
            renderer = gl.GLRenderer(ctx, window.framebuffer_size, frame=ctx.screen)
            ui = SheetUI(window, options.lang)
            try:
                session = _Session(db, session_id, info, proto, options, window, ctx,
                                   renderer, ui, views)
                session.run(run_id)
            finally:
                ui.close()
        how = "finished"
        return _answers_in(db, session_id)
    except FileSystemError as error:
        how = "file system"
        raise FileSystemError(f"{error}; {_saved(db, session_id)}, free space there, then "
                              "rerun the same command to resume") from None
    finally:
        if run_id is not None:
            try:
                db.end_run(run_id, how)
            except ClapviewError:
                pass  # a full disk: the next run finds this process gone and takes over
        db.close()


def _answers_in(db, session_id):
    return db.connection.execute("SELECT COUNT(*) FROM answers WHERE session_id = ?",
                                 (session_id,)).fetchone()[0]


def _saved(db, session_id):
    return (f"every answer given before it is saved ({_answers_in(db, session_id)} in this "
            f"session, in {db.path})")


def _display_lost(db, session_id, run_id):
    """The X server went away mid-session (the process ends after this): the cut
    presentation marked interrupted, the run ended, one line of clapview's own."""
    import sys

    try:
        db.interrupt_presentations(session_id)
        db.end_run(run_id, "display lost")
        saved = _saved(db, session_id)
    except ClapviewError as error:
        saved = f"the database could not be updated ({error})"
    print(error_line(f"the display went away: {saved}, and a presentation cut short is "
                     "shown again; rerun the same command on a display to resume"),
          file=sys.stderr, flush=True)


def run_record(options, proto):
    """Every option that shaped what a run showed, for the runs table."""
    from clapview import __version__
    from clapview.render import antialiasing

    return {"clapview": __version__, "protocol": proto.name,
            "presentation_s": proto.presentation_s / options.speed,
            "simulate": options.simulate, "speed": options.speed, "lang": options.lang,
            "seed_given": options.seed, "force_new_session": options.force_new_session,
            "size": list(options.size), "fullscreen": options.fullscreen,
            "monitor": options.monitor, "refresh_hz": options.refresh_hz,
            "force": options.force, "antialias": antialiasing.DEFAULT}


class _Session:
    def __init__(self, db, session_id, info, proto, options, window, ctx, renderer, ui, views):
        self.db, self.id, self.info, self.proto = db, session_id, info, proto
        self.options, self.window, self.ctx, self.renderer, self.ui = (
            options, window, ctx, renderer, ui)
        self.views = views
        self.participant = (SimulatedParticipant(options.simulate)
                            if options.simulate is not None else None)
        self.background = next(iter(views.values())).at([0.0])[0].background

    def closed(self):
        if self.window.should_close:
            raise ClapviewError("the window was closed: the session is saved and resumes "
                                "with the same command")

    def blank(self):
        self.renderer.frame.use()
        self.renderer.frame.viewport = (0, 0, *self.renderer.size)
        self.renderer.frame.clear(*self.background, 1.0)

    def gui_frame(self, draw, scenes=None):
        self.closed()
        fit_to_window(self.window, self.ctx, self.renderer)
        if scenes:
            self.renderer.render(scenes)
        else:
            self.blank()
        # a person's screen waits for their input; a simulated one answers every few frames
        result = self.ui.frame(draw, wait=self.participant is None)
        self.window.swap()
        return result

    def run(self, run_id):
        plan = self.info["plan"]
        self.renderer.warm_up(next(iter(self.views.values())).at([0.0])[0])
        self.check, _ = measure_refresh(self.window, self.renderer, self.background,
                                        self.options.refresh_hz, self.options.force)
        self.db.add_to_run(run_id, framebuffer_size=list(self.window.framebuffer_size),
                           renderer=self.renderer.renderer_name,
                           pacing=self.check.describe(), vsync=self.check.vsync,
                           ifi_ms=self.check.ifi_s * 1000)
        fresh = not any(self.db.presented(self.id, t.index) for t in plan.trials)
        if fresh:
            self.instructions()
        for trial in plan.trials:
            if self.db.sheet_completed(self.id, trial.index, "single"):
                continue
            if not self.db.presented(self.id, trial.index):
                self.present(trial)
            self.rate(trial)
        if plan.quad and not self.db.sheet_completed(self.id, REVISION_TRIAL, "revised"):
            self.revise(plan)
        self.db.finish_session(self.id)
        self.goodbye()

    def instructions(self):
        frames = 0
        while True:
            frames += 1
            pressed = self.gui_frame(lambda: self.ui.message(self.ui.text["instructions"],
                                                             self.ui.text["start"]))
            if pressed or (self.participant and frames > 5):
                return

    def goodbye(self):
        end = time.monotonic() + (0.1 if self.participant else 1.5)
        while time.monotonic() < end:
            self.gui_frame(lambda: self.ui.message(self.ui.text["done"], "OK"))

    def present(self, trial):
        """The animation for presentation_s / speed, on the refresh grid as in `play`."""
        view = self.views[(trial.magnitude, trial.condition)]
        presentation = self.db.start_presentation(self.id, trial.index)
        log = self.frame_log(presentation, trial.index)
        self.db.name_frame_log(presentation, log.path)
        try:
            shown = self._animate([view], self.proto.presentation_s / self.options.speed,
                                  log=log, label=(trial.condition, trial.magnitude))
        finally:
            log.close()
        sd = pacing.interval_summary(shown.flips)[1]
        self.db.finish_presentation(presentation, shown.frame, shown.missed, sd)

    def frame_log(self, presentation, trial):
        """The presentation's frame log (as `play` writes), in a folder beside the database:
        <database>-frames/session<S>-trial<T>-presentation<P>.csv, numbered on (-2, -3)
        where an older database's log has that name; its name is stored with the
        presentation."""
        folder = Path(self.options.database)
        folder = folder.with_name(folder.stem + "-frames")
        make_folder(folder)
        return FrameLog(folder / f"session{self.id}-trial{trial}-presentation{presentation}.csv",
                        events=False, numbered=True)

    def _animate(self, views, duration_s, draw_gui=None, log=None, label=("", ""),
                 loop=None):
        """Frames of `views` (StimulusScenes: one, or four in 2x2) for duration_s (or
        until draw_gui returns True), on `loop`'s grid (a new one by default); returns
        the FrameLoop (its frame count, missed refreshes and flips). Each frame goes to
        `log` (a FrameLog), if given."""
        loop = loop or FrameLoop(self.window, self.ctx, self.renderer, self.check, log)
        loop.run(lambda: views, duration_s, label=lambda: label,
                 over=(lambda _: self.ui.frame(draw_gui)) if draw_gui else None,
                 after=None if draw_gui else self._poll, stop=self.closed)
        return loop

    def _poll(self):
        self.window.poll()  # the window's events (a close); a participant's keys wait
        return False

    def rate(self, trial):
        answers = self.db.answers(self.id, trial.index, "single")
        self.ui.row = 0
        todo = ([i for i in self.participant.order(trial.index) if i not in answers]
                if self.participant else None)
        while True:
            given = self.gui_frame(lambda: self.ui.rating_sheet(answers))
            if self.participant and self.participant.ready():
                given = (todo.pop(0), None) if todo else "next"
                if given != "next":
                    given = (given[0], self.participant.score(trial.index, given[0]))
            if given == "next":
                self.db.complete_sheet(self.id, trial.index, "single")
                return
            if given:
                item, score = given
                if answers.get(item) != score:
                    self.db.answer(self.id, trial.index, "single", item, score)
                    answers[item] = score

    def revise(self, plan):
        """All four animations in 2x2 while any sheet may be opened and changed; the
        participant finishes when they like."""
        trials = {t.condition: t for t in plan.trials}
        quadrant_trials = [trials[c] for c in plan.quad]
        views = [self.views[(t.magnitude, t.condition)] for t in quadrant_trials]
        first = {t.index: self.db.answers(self.id, t.index, "single") for t in quadrant_trials}
        revised = {t.index: {**first[t.index], **self.db.answers(self.id, t.index, "revised")}
                   for t in quadrant_trials}
        state = {"open": None}
        todo = list(self.participant.revisions()) if self.participant else None
        presentation = self.db.start_presentation(self.id, REVISION_TRIAL)
        labels = [f"{self.ui.text['sheet']} {n}" for n in ("1", "2", "3", "4")]

        def draw():
            imgui = self.ui.imgui
            width, height = self.window.framebuffer_size
            if state["open"] is None:
                self.ui._full_window("revise", (width, 90), (0, height - 90))
                imgui.text(self.ui.text["revise"])
                for i, label in enumerate(labels):
                    if imgui.button(label):
                        state["open"] = i
                    imgui.same_line()
                finished = imgui.button(self.ui.text["finish"])
                imgui.end()
                return "finish" if finished else None
            trial = quadrant_trials[state["open"]]
            given = self.ui.rating_sheet(revised[trial.index], labels[state["open"]],
                                         allow_next=True, size=(width // 2, height),
                                         position=(width // 2 if state["open"] % 2 == 0 else 0, 0))
            if given == "next":
                state["open"] = None
            elif given:
                self._revise_answer(trial.index, revised, *given)
            return None

        loop = None  # one grid for the whole phase: the animations run on through it
        while True:  # a real participant ends it with Finish; a simulated one, when done
            duration = 1.0 / self.options.speed if self.participant else None
            loop = self._animate(views, duration, draw_gui=draw, loop=loop)
            if not self.participant or not todo:
                break
            quadrant, item, score = todo.pop(0)
            state["open"] = quadrant
            self._revise_answer(quadrant_trials[quadrant].index, revised, item, score)
        self.db.finish_presentation(presentation, loop.frame, loop.missed,
                                    pacing.interval_summary(loop.flips)[1])
        self.db.complete_sheet(self.id, REVISION_TRIAL, "revised")

    def _revise_answer(self, trial, revised, item, score):
        if revised[trial].get(item) != score:
            self.db.answer(self.id, trial, "revised", item, score)
            revised[trial][item] = score
