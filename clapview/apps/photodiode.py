"""The photodiode patch: a small square in a corner of each view, white on the first frame
of each palm contact and black otherwise, so a light sensor and an oscilloscope can time
when contacts really reach the screen (what no software log can see). Drawn over the frame
the renderer made, before it is read back or shown."""

from clapview.model.motion import contact_onsets

CORNERS = ("top-left", "top-right", "bottom-left", "bottom-right")
SIZE_PX = 40


def patch_rect(corner, view_rect, size_px=SIZE_PX):
    """The patch's (x, y, w, h) in GL's lower-left origin, in `corner` of a view."""
    x, y, w, h = view_rect
    side = min(size_px, w, h)
    left = x if corner.endswith("left") else x + w - side
    bottom = y + h - side if corner.startswith("top") else y
    return left, bottom, side, side


def draw(renderer, animations, time_s, frame_s, corner, size_px=SIZE_PX):
    """Draw each view's patch for stimulus time `time_s`; returns which are lit."""
    lit = []
    for rect, animation in zip(renderer.view_rects(len(animations)), animations):
        on = bool(contact_onsets(animation.clap_schedule, [time_s], frame_s)[0])
        level = 1.0 if on else 0.0
        renderer.frame.use()
        renderer.frame.clear(level, level, level, 1.0, viewport=patch_rect(corner, rect,
                                                                           size_px))
        lit.append(on)
    return lit
