"""Live presentation (SPEC section 8): frames on the refresh grid, a frame log, keys.

The loop: plan the refresh the next frame will be shown at, draw the pose of that
refresh's time, (self-paced: wait for it), swap, finish, timestamp, log, read keys.
"""

import csv
import sys
import time
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path

from clapview import defaults, stimuli
from clapview.apps import pacing
from clapview.errors import ClapviewError, error_line
from clapview.files import write_failure
from clapview.model.conditions import CONDITION_IDS, MAGNITUDES
from clapview.scene import StimulusScenes

DIGIT_CONDITIONS = {str((i + 1) % 10): cid for i, cid in enumerate(CONDITION_IDS)}  # 0 -> x
MAGNITUDE_NAMES = tuple(MAGNITUDES)


@dataclass
class PlayOptions:
    condition: str = defaults.CONDITION
    magnitude: str = defaults.MAGNITUDE
    quad: tuple = defaults.QUAD
    start_in_quad: bool = False
    fullscreen: bool = False
    monitor: int = 0
    refresh_hz: float = defaults.REFRESH_HZ
    duration_s: float | None = None
    frame_log: str | None = None
    blind: bool = False
    force: bool = False
    size: tuple = defaults.SIZE
    samples: int = defaults.SAMPLES  # with antialias "msaa"
    antialias: str = defaults.ANTIALIAS


@dataclass
class Presentation:
    """What is on screen: pure state that keys change (no window, no clock)."""

    condition: str
    magnitude: str
    quad: tuple
    quad_mode: bool = False
    hud: bool = False
    blind: bool = False
    _views: dict = field(default_factory=dict)

    def views(self):
        """StimulusScenes for what is shown now: one condition, or the four of 2x2."""
        ids = self.quad if self.quad_mode else (self.condition,)
        return [self._view(cid) for cid in ids]

    def _view(self, cid):
        key = (cid, self.magnitude)
        if key not in self._views:
            self._views[key] = StimulusScenes(stimuli.schedule_for(cid, self.magnitude))
        return self._views[key]

    def prepare(self):
        """Build the views of the condition and of the four, raising on a bad one."""
        for cid in (self.condition, *self.quad):
            self._view(cid)

    def press(self, key):
        """Apply a key (except those the loop handles itself); returns what it did."""
        if key in DIGIT_CONDITIONS:
            self.condition = DIGIT_CONDITIONS[key]
            self.quad_mode = False
            return f"condition {self.condition}"
        if key in ("left", "right"):
            step = 1 if key == "right" else -1
            index = (CONDITION_IDS.index(self.condition) + step) % len(CONDITION_IDS)
            self.condition = CONDITION_IDS[index]
            return f"condition {self.condition}"
        if key in ("up", "down"):
            step = 1 if key == "up" else -1
            index = min(max(MAGNITUDE_NAMES.index(self.magnitude) + step, 0),
                        len(MAGNITUDE_NAMES) - 1)
            self.magnitude = MAGNITUDE_NAMES[index]
            return f"magnitude {self.magnitude}"
        if key == "q":
            self.quad_mode = not self.quad_mode
            return "quad " + ("on" if self.quad_mode else "off")
        if key == "h":
            if self.blind:
                return "hud refused (blind)"
            self.hud = not self.hud
            return "hud " + ("on" if self.hud else "off")
        return None

    def shown(self):
        """The condition on screen, or the four of 2x2 joined by commas."""
        return ",".join(self.quad) if self.quad_mode else self.condition

    def label(self):
        return f"{self.shown()} {self.magnitude}"


class ScenesAhead:
    """Each view's Scenes for the refreshes ahead, computed in blocks: the model evaluates
    a block of times in one batched call for about twice the cost of one (0.38 against
    0.17 ms), and a 2x2 frame would otherwise spend ~0.7 ms of its refresh on four.

    A block holds the Scenes of the clock's times for the next refreshes as the clock
    stands; a refresh whose time is not in it (the clock restarted, paused, or running on
    past the block) computes a new one. Views in different places of the frame get blocks
    of different lengths, so that the four of a 2x2 rarely refill on the same frame."""

    BLOCK = 75  # refreshes: one second at 75 Hz
    STAGGER = 8  # refreshes more per place in the frame

    def __init__(self):
        self._blocks = {}  # view -> {stimulus time: Scene}

    def scene(self, view, clock, refresh, place=0):
        time_s = clock.time_at(refresh)
        block = self._blocks.get(view)
        if block is None or time_s not in block:
            ahead = range(refresh, refresh + self.BLOCK + self.STAGGER * place)
            times = list(dict.fromkeys(clock.time_at(r) for r in ahead))  # paused: one
            block = self._blocks[view] = dict(zip(times, view.at(times)))
        return block[time_s]


class FramesAhead:
    """The Scenes of the views ahead (ScenesAhead), and the next frame's draw prepared
    while the frame before it waits for its refresh (GLRenderer.prepare): its numpy work,
    about 1.4 ms of a 2x2 frame here, then no longer delays the frame. A prepared frame
    is drawn only if the next frame turns out the same (same Scenes, same frame size):
    a key, a late frame or a resize in between make it compute afresh."""

    def __init__(self, renderer):
        self.renderer = renderer
        self.ahead = ScenesAhead()
        self.plan = None

    def scenes(self, views, clock, refresh):
        return [self.ahead.scene(view, clock, refresh, place)
                for place, view in enumerate(views)]

    def render(self, views, clock, refresh):
        """Draw the frame of `refresh` (with the plan prepared for it, if it holds)."""
        self.renderer.render(self.scenes(views, clock, refresh), self.plan)
        self.plan = None

    def prepare(self, views, clock, refresh):
        self.plan = self.renderer.prepare(self.scenes(views, clock, refresh))


class FrameLog:
    """The per-frame CSV (SPEC section 11) and, beside it, the key events on the same clock.

    Rows are flushed as written, so a log is complete up to the last frame whatever
    ends the presentation. An existing log is never overwritten.
    """

    # draw_ms: from the frame's start to its drawing done, before any wait for its refresh;
    # a late frame with a short draw_ms was held up by the machine, not by the frame
    FRAME_COLUMNS = ["frame", "refresh", "flip_time", "condition", "magnitude", "missed",
                     "stimulus_time", "paused", "pacing", "draw_ms"]
    EVENT_COLUMNS = ["time", "key", "action", "effective_frame"]

    def __init__(self, path=None, events=True, numbered=False):
        """`path`: None for a new name of its own in the current folder
        (clapview-frames-<date>-<time>.csv). `numbered`: where the name is taken, the
        next free one of NAME-2.csv, NAME-3.csv, ... instead of a refusal. `events`: also
        keep the key-event log beside it (the player's keys)."""
        self._files = []
        self.rows = 0
        base = Path(path) if path is not None else Path(default_log_path())
        for attempt in range(1, 1000) if (numbered or path is None) else (1,):
            self.path = base if attempt == 1 else base.with_stem(f"{base.stem}-{attempt}")
            self.events_path = self.path.with_name(self.path.stem + ".events.csv")
            try:
                self._frames = self._open(self.path, self.FRAME_COLUMNS)
                if events:
                    self._events = self._open(self.events_path, self.EVENT_COLUMNS)
                return
            except FileExistsError as error:
                self.discard()
                taken = error.filename
            except BaseException:
                self.discard()
                raise
        raise ClapviewError(f"{taken} exists; a frame log is never overwritten")

    def _open(self, path, columns):
        try:
            stream = open(path, "x", newline="")
        except FileExistsError:
            raise
        except OSError as error:
            raise write_failure(error, path, "frame log") from None
        self._files.append(stream)
        log = stream, csv.writer(stream)
        self._write(log, columns)
        return log

    def frame(self, *row):
        self._write(self._frames, row)
        self.rows += 1

    def event(self, *row):
        self._write(self._events, row)

    def _write(self, log, row):
        stream, writer = log
        try:
            writer.writerow(row)
            stream.flush()
        except OSError as error:  # a full disk: every row before this one is in the file
            raise write_failure(error, stream.name, "frame log") from None

    def close(self):
        for stream in self._files:
            try:
                stream.close()
            except OSError:
                pass  # a row the file system refused: already reported by _write
        self._files = []

    def discard(self):
        """Close and remove the files this log made (a presentation that never began)."""
        made = [Path(stream.name) for stream in self._files]
        self.close()
        for path in made:
            path.unlink(missing_ok=True)


def default_log_path():
    return f"clapview-frames-{datetime.now():%Y%m%d-%H%M%S}.csv"


def hud_image(lines, font_px=18):
    """The HUD's text as an RGBA array, drawn by Pillow's FreeType renderer."""
    import numpy as np
    from PIL import Image, ImageDraw, ImageFont

    font = ImageFont.load_default(size=font_px)
    line_height = int(font_px * 1.35)
    width = int(max(font.getlength(line) for line in lines)) + 16
    image = Image.new("RGBA", (width, line_height * len(lines) + 12), (0, 0, 0, 150))
    draw = ImageDraw.Draw(image)
    for i, line in enumerate(lines):
        draw.text((8, 6 + i * line_height), line, font=font, fill=(255, 255, 255, 255))
    return np.asarray(image)


def play(options, out=sys.stdout, err=sys.stderr):
    """Present until Esc, the window closing, or `duration_s`; returns the summary."""
    from clapview.apps.window import Window, require_display
    from clapview.render import gl
    from clapview.render.overlay import Overlay

    launched = time.perf_counter()
    state = Presentation(options.condition, options.magnitude, tuple(options.quad),
                         quad_mode=options.start_in_quad, blind=options.blind)
    if len(state.quad) != 4:
        raise ClapviewError(f"--quad takes four conditions, got {len(state.quad)}")
    state.prepare()  # refuse bad conditions and magnitudes before anything opens
    if options.duration_s is not None and options.duration_s <= 0:
        raise ClapviewError(f"--duration must be positive seconds, got {options.duration_s}")
    if options.frame_log is not None and Path(options.frame_log).exists():
        raise ClapviewError(f"{options.frame_log} exists; a frame log is never overwritten")
    require_display("play")
    log = FrameLog(options.frame_log)
    title = "clapview" if options.blind else f"clapview - {state.label()}"
    try:
        with Window(title, options.size, options.fullscreen, options.monitor,
                    options.refresh_hz, options.force) as window:
            window.on_display_lost(lambda: print(error_line(
                f"the display went away: the frame log {log.path} holds every frame "
                "shown"), file=err, flush=True))
            ctx = gl.create_context(window=True)
            renderer = gl.GLRenderer(ctx, window.framebuffer_size, options.samples,
                                     frame=ctx.screen, antialias=options.antialias)
            summary = _present(window, ctx, renderer, Overlay(ctx), state, log, options,
                               launched, err)
    except BaseException:
        if log.rows:
            log.close()  # what was shown stays logged
        else:
            log.discard()  # a presentation that never began leaves no file
        raise
    log.close()
    print(summary_text(summary, log.path), file=out)
    return summary


def measure_refresh(window, renderer, background, refresh_hz, force):
    """Time MEASURE_FLIPS swaps of the background: the refresh, and whether vsync exists
    (every other swap begun late, pacing.PROBE_DELAY_FRACTION of a refresh).
    Returns the RefreshCheck and the last flip's time."""
    flips, swaps, delays = [], [], []
    probe_s = pacing.PROBE_DELAY_FRACTION / refresh_hz
    for k in range(pacing.MEASURE_FLIPS):
        renderer.frame.use()
        renderer.frame.viewport = (0, 0, *renderer.size)
        renderer.frame.clear(*background, 1.0)
        renderer.ctx.finish()
        delays.append(probe_s if k % 2 else 0.0)
        if delays[-1]:
            _busy_wait(delays[-1])
        swap_start = time.perf_counter()
        window.swap()
        renderer.ctx.finish()
        flips.append(time.perf_counter())
        swaps.append(flips[-1] - swap_start)
        window.poll()
    return pacing.check_refresh(flips, refresh_hz, force, swaps, delays), flips[-1]


def _busy_wait(seconds):
    """Exactly this long (a sleep may overshoot by more than the probe's delay)."""
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass


def fit_to_window(window, ctx, renderer):
    """Follow the window's framebuffer size (fullscreen toggles, resizes)."""
    if window.framebuffer_size != renderer.size:
        renderer.resize(window.framebuffer_size, ctx.screen)


def flip_on_grid(window, ctx, pacer, refresh, meanwhile=None):
    """Show the frame just drawn at `refresh`: finish drawing it (the moment is returned),
    run `meanwhile` if the swap is at least PREPARE_AHEAD_S away (the next frame's
    preparation), wait for its refresh when self-paced, swap, finish, then stamp the flip
    on the monotonic clock. Returns (flip time, refresh, missed, time the drawing was done).

    llvmpipe rasterizes only when flushed: without the first finish the whole frame would
    be drawn inside the swap, after the wait, and every flip would be late by that long."""
    ctx.finish()
    drawn = time.perf_counter()
    if meanwhile is not None and pacer.time_left(refresh) >= pacing.PREPARE_AHEAD_S:
        meanwhile()
    if pacer.self_paced:
        pacer.wait_for(refresh)
    window.swap()
    ctx.finish()
    flip = time.perf_counter()
    shown, missed = pacer.record_flip(flip)
    return flip, shown, missed, drawn


def _present(window, ctx, renderer, overlay, state, log, options, launched, err):
    first_scene = state.views()[0].at([0.0])[0]
    renderer.warm_up(first_scene)
    check, last_flip = measure_refresh(window, renderer, first_scene.background,
                                       options.refresh_hz, options.force)
    first_flip = last_flip
    print(f"clapview: {check.describe()}", file=err)
    pacer = pacing.Pacer(check.ifi_s, time.perf_counter, time.sleep, not check.vsync,
                         check.swap_s)
    pacer.start(last_flip)
    clock = pacing.StimulusClock(check.ifi_s)
    clock.restart(1)
    pacing_name = "vsync" if check.vsync else "self"
    end_refresh = None if options.duration_s is None else round(options.duration_s / check.ifi_s)
    flips, missed_total, frame, hud_text = [], 0, 0, None
    frames = FramesAhead(renderer)
    first_stimulus = None
    while not window.should_close:
        refresh = pacer.next_refresh()
        if end_refresh is not None and refresh > end_refresh:
            break
        started = time.perf_counter()
        stimulus_time = clock.time_at(refresh)
        fit_to_window(window, ctx, renderer)
        frames.render(state.views(), clock, refresh)
        if state.hud and not state.blind:
            text = _hud_lines(state, stimulus_time, missed_total, pacing_name)
            if text != hud_text:
                overlay.set_image(hud_image(text))
                hud_text = text
            overlay.draw(renderer.frame, renderer.size, 12, 12)
        flip, refresh, missed, drawn = flip_on_grid(
            window, ctx, pacer, refresh,
            meanwhile=lambda: frames.prepare(state.views(), clock, refresh + 1))
        first_stimulus = first_stimulus or flip
        flips.append(flip)
        missed_total += missed
        log.frame(frame, refresh, f"{flip - first_flip:.6f}", state.shown(),
                  state.magnitude, missed, f"{stimulus_time:.6f}", int(clock.paused),
                  pacing_name, f"{(drawn - started) * 1000:.3f}")
        frame += 1
        for event_time, key in window.poll():
            action = _apply_key(key, state, clock, window, pacer.last_refresh + 1)
            log.event(f"{event_time - first_flip:.6f}", key, action or "", frame)
            if action == "quit":
                return _summary(flips, missed_total, check, launched, first_stimulus)
            if action and not state.blind:
                window.set_title(f"clapview - {state.label()}")
    return _summary(flips, missed_total, check, launched, first_stimulus)


def _apply_key(key, state, clock, window, next_refresh):
    if key == "escape":
        return "quit"
    if key == "space":
        clock.toggle_pause(next_refresh)
        return "pause" if clock.paused else "resume"
    if key == "r":
        clock.restart(next_refresh)
        return "restart"
    if key == "f":
        window.toggle_fullscreen()
        return "fullscreen " + ("on" if window.fullscreen else "off")
    return state.press(key)


def _hud_lines(state, stimulus_time, missed_total, pacing_name):
    return (f"condition {state.label()}",
            f"time {stimulus_time:7.1f} s",
            f"missed refreshes {missed_total}",
            f"pacing {pacing_name}")


def _summary(flips, missed_total, check, launched, first_stimulus):
    mean, sd, largest = pacing.interval_summary(flips)
    return {
        "frames": len(flips),
        "missed_refreshes": missed_total,
        "interval_ms_mean": mean,
        "interval_ms_sd": sd,
        "interval_ms_max": largest,
        "pacing": check.describe(),
        "vsync": check.vsync,
        "first_stimulus_frame_s": (first_stimulus - launched) if first_stimulus else None,
    }


def summary_text(summary, log_path):
    return (f"frames {summary['frames']}, missed refreshes {summary['missed_refreshes']}, "
            f"interval mean {summary['interval_ms_mean']:.3f} ms, "
            f"SD {summary['interval_ms_sd']:.3f} ms, max {summary['interval_ms_max']:.3f} ms; "
            f"{summary['pacing']}; frame log {log_path}")
