"""The Frame uniform block (shaders/frame.glsl) as std140 lays it out: one table that the GL
renderer packs its uniforms by and that the page's WebGL2 renderer receives in the site's
data, so the two cannot disagree about where a member lies."""

import numpy as np

BINDING = 0  # the block's binding point
FLOATS = 56  # its std140 size: two mat4, four vec3+float, a vec2 and two floats, padded
# each member's first float and length
MEMBERS = {"view_projection": (0, 16), "inverse_view_projection": (16, 16),
           "light_direction": (32, 3), "diffuse": (35, 1), "eye": (36, 3),
           "ambient": (39, 1), "camera_right": (40, 3), "focal_px": (43, 1),
           "camera_up": (44, 3), "depth_push_px": (47, 1), "viewport_size": (48, 2),
           "band_inner_px": (50, 1), "band_outer_px": (51, 1)}


def pack(values):
    """The block's bytes from a mapping of every member's name to its value(s)."""
    block = np.zeros(FLOATS, dtype="f4")
    for name, (first, length) in MEMBERS.items():
        block[first:first + length] = values[name]
    return block.tobytes()
