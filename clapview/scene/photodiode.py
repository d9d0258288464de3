"""The photodiode patch: a small square in a corner, white on the first frame of each palm
contact and black otherwise (or white and black on alternate frames), so a light sensor
and an oscilloscope can time when contacts, or frames, really reach the screen (what no
software log can see). Drawn over the frame the renderer made, before it is read back or
shown; in 2x2, one patch per view or one for the whole frame."""

from dataclasses import dataclass

from clapview.errors import ClapviewError
from clapview.model.motion import contact_onsets

CORNERS = ("top-left", "top-right", "bottom-left", "bottom-right")
MODES = ("contact", "alternate")  # lit on contact onsets / on every other frame
LAYOUTS = ("views", "frame")  # a patch in each view's corner / one in the frame's
SIZE_PX = 40


def patch_rect(corner, view_rect, size_px=SIZE_PX):
    """The patch's (x, y, w, h) in GL's lower-left origin, in `corner` of a view."""
    x, y, w, h = view_rect
    side = min(round(size_px), w, h)
    left = x if corner.endswith("left") else x + w - side
    bottom = y + h - side if corner.startswith("top") else y
    return left, bottom, side, side


@dataclass(frozen=True)
class Patch:
    """Where the patch is, how large, and what lights it."""

    corner: str
    size_px: float = SIZE_PX
    mode: str = "contact"
    layout: str = "views"

    def __post_init__(self):
        for value, allowed, what in ((self.corner, CORNERS, "corner"),
                                     (self.mode, MODES, "mode"),
                                     (self.layout, LAYOUTS, "layout")):
            if value not in allowed:
                raise ClapviewError(f"photodiode {what} is one of {', '.join(allowed)}, "
                                    f"not {value!r}")
        if not 1 <= self.size_px <= 1000:
            raise ClapviewError(f"the photodiode patch is 1 to 1000 px, not {self.size_px:g}")

    def lit(self, animations, time_s, frame_s, frame_index, since_s=None):
        """Which patches are white on this frame: one per view, or one for the frame
        (white where any view's contact begins). `since_s`: the stimulus time since the
        frame shown before this one, where a live player skipped frames (skip, not slow):
        a contact that began in them lights this frame, the first to show it; 0 (paused:
        the pose of the frame before) lights nothing; None or below 0 (the first frame, a
        restart): one frame_s."""
        since = frame_s if since_s is None or since_s < 0 else since_s
        if self.mode == "alternate":
            on = [frame_index % 2 == 0] * len(animations)
        else:
            on = [bool(contact_onsets(animation.clap_schedule, [time_s], since)[0])
                  for animation in animations]
        return on if self.layout == "views" else [any(on)]

    def draw(self, renderer, animations, time_s, frame_s, frame_index, since_s=None):
        """Draw the patches of the frame `frame_index` (stimulus time `time_s`, `since_s`
        as `lit` takes it); returns which are lit."""
        lit = self.lit(animations, time_s, frame_s, frame_index, since_s)
        rects = (renderer.view_rects(len(animations)) if self.layout == "views"
                 else [(0, 0, *renderer.size)])
        renderer.frame.use()
        for rect, on in zip(rects, lit):
            level = 1.0 if on else 0.0
            renderer.frame.clear(level, level, level, 1.0,
                                 viewport=patch_rect(self.corner, rect, self.size_px))
        return lit

    def describe(self):
        return (f"photodiode patch {self.size_px:.3g} px, {self.corner}, "
                f"{'on contacts' if self.mode == 'contact' else 'alternating'}, "
                f"{'per view' if self.layout == 'views' else 'one for the frame'}")


def patch_from(corner, size, mode, layout, viewing):
    """The Patch that --photodiode and its options (or a protocol) ask for; None without
    a corner, where its other options are refused rather than ignored. `size`: (value,
    'px' or 'deg') as viewing.parse_length gives it, or None for SIZE_PX; degrees are
    converted on `viewing`'s monitor profile."""
    if corner is None:
        given = [name for name, value in (("size", size), ("mode", mode), ("layout", layout))
                 if value is not None]
        if given:
            raise ClapviewError(f"--photodiode-{given[0]} needs --photodiode CORNER")
        return None
    size_px = SIZE_PX
    if size is not None:
        value, unit = size
        if unit == "deg" and viewing.profile is None:
            raise ClapviewError("a photodiode patch in degrees needs a monitor profile "
                                "(--monitor-profile NAME)")
        size_px = viewing.profile.pixels(value) if unit == "deg" else value
    return Patch(corner, size_px, mode or "contact", layout or "views")
