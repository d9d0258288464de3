"""The glfw window: monitor and mode choice, swaps, key events. The only module that
imports glfw."""

import os
import time

from clapview import defaults
from clapview.errors import ClapviewError
from clapview.render import llvmpipe

KEY_NAMES = {}  # glfw key code -> name, filled on first use (glfw imports lazily)


def no_display(command="play"):
    """What to say where `clapview COMMAND` finds no display."""
    other = ("use `clapview export` for a video, or run under a virtual display with "
             "`xvfb-run clapview play`" if command == "play" else
             f"run it at the lab's screen, or under a virtual display with "
             f"`xvfb-run clapview {command}`")
    return f"no display was found, and `clapview {command}` needs one: {other}"


def require_display(command="play"):
    """Refuse, before anything is made, where there is no display to open a window on."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ClapviewError(no_display(command))


def _glfw(command):
    try:
        import glfw
    except ImportError as error:  # the shared library itself is missing
        raise ClapviewError(f"glfw is not usable here ({error}); "
                            f"{no_display(command)}") from None
    if not KEY_NAMES:
        for digit in range(10):
            KEY_NAMES[getattr(glfw, f"KEY_{digit}")] = str(digit)
        for name in ("LEFT", "RIGHT", "UP", "DOWN", "Q", "SPACE", "R", "F", "H", "ESCAPE"):
            KEY_NAMES[getattr(glfw, f"KEY_{name}")] = name.lower()
    return glfw


def choose_mode(current, modes, refresh_hz, fullscreen, force, monitor_index=0):
    """The video mode to present in (glfw vidmode tuples: .size, .refresh_rate).

    A monitor that reports no rate (0, as Xvfb's does) keeps its mode and is judged by the
    measured flips. Otherwise a refresh no mode offers is refused, and so is a window
    whose monitor runs at another rate (a window cannot change it), unless `force`.
    """
    wanted = round(refresh_hz)
    if not current.refresh_rate or current.refresh_rate == wanted:
        return current
    matching = [mode for mode in modes if mode.refresh_rate == wanted]
    largest = max(matching, key=lambda m: m.size.width * m.size.height, default=None)
    if force:
        return largest if largest and fullscreen else current
    if not matching:
        rates = ", ".join(f"{rate} Hz" for rate in sorted({m.refresh_rate for m in modes}))
        raise ClapviewError(f"monitor {monitor_index} cannot refresh at {refresh_hz:g} Hz "
                            f"(its modes: {rates})")
    if not fullscreen:
        raise ClapviewError(
            f"monitor {monitor_index} runs at {current.refresh_rate} Hz and a window cannot "
            f"change that: use --fullscreen, or set the display to {refresh_hz:g} Hz")
    return largest


def fitted_size(asked, room, monitor_index=0):
    """A window's size on a screen that holds at most `room` (width, height: the monitor's
    work area, less the window manager's frame): `asked` (--size) where it fits whole,
    refused where it would be cut off; without one, defaults.SIZE with each side cut to
    what the screen holds."""
    if asked is None:
        return min(defaults.SIZE[0], room[0]), min(defaults.SIZE[1], room[1])
    if asked[0] > room[0] or asked[1] > room[1]:
        raise ClapviewError(f"--size {asked[0]}x{asked[1]} does not fit monitor "
                            f"{monitor_index}'s screen, which holds a window of "
                            f"{room[0]}x{room[1]} at most: give a smaller --size, or leave "
                            "it out to fit the screen")
    return tuple(asked)


def size_limit(size, room, fullscreen, monitor_index):
    """What bounds a window of `size`, in words for a refusal of a figure it cannot hold."""
    if fullscreen:
        return f"fullscreen on monitor {monitor_index} is {size[0]}x{size[1]}"
    return (f"the window is {size[0]}x{size[1]} (--size), and monitor {monitor_index}'s "
            f"screen holds {room[0]}x{room[1]} at most")


def planned_size(asked, fullscreen, monitor_index, command):
    """Before anything is made: the size a Window of these options will have on the
    monitor as it is now, and size_limit's words for it (the frame a window manager adds is
    known only once the window exists: Window refuses again with it)."""
    glfw = _glfw(command)
    if not glfw.init():
        raise ClapviewError(no_display(command))
    try:
        monitor = _monitor(glfw, monitor_index)
        if fullscreen:
            mode = glfw.get_video_mode(monitor).size
            size = room = (mode.width, mode.height)
        else:
            room = tuple(glfw.get_monitor_workarea(monitor)[2:])
            size = fitted_size(asked, room, monitor_index)
        return size, size_limit(size, room, fullscreen, monitor_index)
    finally:
        glfw.terminate()


def _monitor(glfw, index):
    monitors = glfw.get_monitors()
    if not 0 <= index < len(monitors):
        listing = "; ".join(f"{i}: {glfw.get_monitor_name(m).decode(errors='replace')}"
                            for i, m in enumerate(monitors))
        raise ClapviewError(f"monitor {index} does not exist "
                            f"({len(monitors)} found: {listing or 'none'})")
    return monitors[index]


class Window:
    """A GL 3.3 core window, windowed or fullscreen on a chosen monitor at a refresh rate.
    A window opens on its monitor's work area, sized by fitted_size (`size` None: the
    default, as much of it as the screen holds).

    Use as a context manager; key presses arrive from `poll()` as (time, key name), with
    times from time.perf_counter, the clock the flips are stamped with.
    """

    def __init__(self, title, size, fullscreen=False, monitor_index=0,
                 refresh_hz=defaults.REFRESH_HZ,
                 force=False, command="play"):
        require_display(command)
        llvmpipe.configure_process()  # before glfw makes the GL context
        glfw = self.glfw = _glfw(command)
        if not glfw.init():
            raise ClapviewError(no_display(command))
        try:
            self._open(title, size, fullscreen, monitor_index, refresh_hz, force)
        except BaseException:
            glfw.terminate()
            raise
        self._events = []
        glfw.set_key_callback(self.handle, self._on_key)

    def _open(self, title, size, fullscreen, monitor_index, refresh_hz, force):
        glfw = self.glfw
        self.monitor = _monitor(glfw, monitor_index)
        self.monitor_index = monitor_index
        self.mode = choose_mode(glfw.get_video_mode(self.monitor),
                                glfw.get_video_modes(self.monitor), refresh_hz, fullscreen,
                                force, monitor_index)
        self.refresh_hz = refresh_hz
        glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
        glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
        glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
        glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
        glfw.window_hint(glfw.DOUBLEBUFFER, True)
        # depth, no stencil (nothing uses one): a frame's clear then overwrites the depth
        # buffer instead of keeping stencil bits in it (measured: BENCHMARKS.md)
        glfw.window_hint(glfw.DEPTH_BITS, 24)
        glfw.window_hint(glfw.STENCIL_BITS, 0)
        glfw.window_hint(glfw.RESIZABLE, False)
        glfw.window_hint(glfw.REFRESH_RATE, round(refresh_hz))
        area_x, area_y, area_width, area_height = glfw.get_monitor_workarea(self.monitor)
        self.room = (area_width, area_height)
        self.windowed_position = (area_x, area_y)
        if fullscreen:
            self.handle = glfw.create_window(self.mode.size.width, self.mode.size.height,
                                             title, self.monitor, None)
        else:
            # hidden until it is sized and placed: the window manager's frame around it
            # is known only once the window exists
            glfw.window_hint(glfw.VISIBLE, False)
            self.handle = glfw.create_window(*(size or defaults.SIZE), title, None, None)
        if not self.handle:
            raise ClapviewError("could not open an OpenGL 3.3 core window on this display")
        self.fullscreen = fullscreen
        if fullscreen:  # the size F returns to: --size, or the default fitted
            fits = size is not None and size[0] <= area_width and size[1] <= area_height
            self.windowed_size = fitted_size(size if fits else None, self.room)
        else:
            left, top, right, bottom = glfw.get_window_frame_size(self.handle)
            self.room = (area_width - left - right, area_height - top - bottom)
            self.windowed_size = fitted_size(size, self.room, monitor_index)
            self.windowed_position = (area_x + left, area_y + top)
            glfw.set_window_size(self.handle, *self.windowed_size)
            glfw.set_window_pos(self.handle, *self.windowed_position)
            glfw.show_window(self.handle)
        glfw.make_context_current(self.handle)
        glfw.swap_interval(1)

    def _on_key(self, handle, key, scancode, action, mods):
        if action == self.glfw.PRESS and key in KEY_NAMES:
            self._events.append((time.perf_counter(), KEY_NAMES[key]))

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        if self.handle:
            self.glfw.destroy_window(self.handle)
            self.handle = None
        self.glfw.terminate()

    def size_limit(self):
        """What bounds the window's size now, in words (for a figure it cannot hold)."""
        size = (self.mode.size.width, self.mode.size.height) if self.fullscreen else \
            self.windowed_size
        return size_limit(size, self.room, self.fullscreen, self.monitor_index)

    @property
    def framebuffer_size(self):
        return tuple(self.glfw.get_framebuffer_size(self.handle))

    @property
    def should_close(self):
        return bool(self.glfw.window_should_close(self.handle))

    def swap(self):
        self.glfw.swap_buffers(self.handle)

    def poll(self):
        """Key presses since the last poll, as (perf_counter time, key name)."""
        self.glfw.poll_events()
        events, self._events = self._events, []
        return events

    def on_display_lost(self, callback):
        """Where the X server goes away (killed, a cable, a crashed session), Xlib calls
        its I/O error handler and then ends the process with its own "XIO: fatal IO error"
        and exit 1. Here `callback` runs first (it may write to the database and print
        clapview's line), then the process ends with exit 2. Handler and process end are
        Xlib's rule: its handler must not return into it."""
        import ctypes
        import ctypes.util

        if not os.environ.get("DISPLAY"):
            return
        try:
            xlib = ctypes.CDLL(ctypes.util.find_library("X11") or "libX11.so.6")
        except OSError:
            return  # no Xlib here: glfw runs on something else (Wayland)
        handler_type = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p)

        def handler(display):
            try:
                callback()
            finally:
                os._exit(2)

        self._display_lost = handler_type(handler)  # kept alive as long as the window
        xlib.XSetIOErrorHandler.argtypes = [handler_type]
        xlib.XSetIOErrorHandler.restype = ctypes.c_void_p
        xlib.XSetIOErrorHandler(self._display_lost)

    def wait(self, timeout_s):
        """Sleep until an event arrives or timeout_s passes (an idle screen draws nothing
        meanwhile); True if it returned early, for an event."""
        start = time.perf_counter()
        self.glfw.wait_events_timeout(timeout_s)
        return time.perf_counter() - start < 0.9 * timeout_s

    def set_title(self, title):
        self.glfw.set_window_title(self.handle, title)

    def toggle_fullscreen(self):
        glfw = self.glfw
        if self.fullscreen:
            glfw.set_window_monitor(self.handle, None, *self.windowed_position,
                                    *self.windowed_size, 0)
        else:
            glfw.set_window_monitor(self.handle, self.monitor, 0, 0, self.mode.size.width,
                                    self.mode.size.height, round(self.refresh_hz))
        self.fullscreen = not self.fullscreen
        glfw.swap_interval(1)


def connected_monitors():
    """Each monitor glfw sees: index, name, physical size (mm, as the monitor reports it),
    current mode and every mode (width, height, refresh Hz). Refused without a display."""
    import warnings

    require_display("monitors")
    glfw = _glfw("monitors")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # glfw's own warning: the line below says it
        started = glfw.init()
    if not started:
        raise ClapviewError(no_display("monitors"))
    try:
        found = []
        for index, monitor in enumerate(glfw.get_monitors()):
            def as_mode(mode):
                return [mode.size.width, mode.size.height, mode.refresh_rate]

            modes = sorted({tuple(as_mode(m)) for m in glfw.get_video_modes(monitor)},
                           reverse=True)
            found.append({"index": index,
                          "name": glfw.get_monitor_name(monitor).decode(errors="replace"),
                          "physical_mm": list(glfw.get_monitor_physical_size(monitor)),
                          "mode": as_mode(glfw.get_video_mode(monitor)),
                          "modes": [list(m) for m in modes]})
        return found
    finally:
        glfw.terminate()
