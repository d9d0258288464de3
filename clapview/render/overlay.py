"""An RGBA image (the experimenter's HUD) blended over a frame at a pixel position."""

import moderngl
import numpy as np

from clapview.render.mesh import load_shader


class Overlay:
    """Holds one image; `draw` blends it over a framebuffer with its top-left at (x, y)."""

    def __init__(self, ctx):
        self.ctx = ctx
        self.program = ctx.program(vertex_shader=load_shader("overlay.vert"),
                                   fragment_shader=load_shader("overlay.frag"))
        self.vao = ctx.vertex_array(self.program, [])
        self.texture = None

    def set_image(self, rgba):
        """rgba: (height, width, 4) uint8, top row first."""
        height, width = rgba.shape[:2]
        if self.texture is None or self.texture.size != (width, height):
            if self.texture is not None:
                self.texture.release()
            self.texture = self.ctx.texture((width, height), 4)
            self.texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
        # texture row 0 is the image's top row: the shader samples v = 1 at the rectangle's
        # bottom edge (a flip here as well would draw the HUD upside down)
        self.texture.write(np.ascontiguousarray(rgba).tobytes())

    def draw(self, framebuffer, frame_size, x, y):
        if self.texture is None:
            return
        width, height = self.texture.size
        frame_width, frame_height = frame_size
        left, right = 2 * x / frame_width - 1, 2 * (x + width) / frame_width - 1
        top, bottom = 1 - 2 * y / frame_height, 1 - 2 * (y + height) / frame_height
        framebuffer.use()
        framebuffer.viewport = (0, 0, *frame_size)
        self.ctx.enable_only(moderngl.BLEND)
        self.ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        self.texture.use(0)
        self.program["image"].value = 0
        self.program["rect"].value = (left, bottom, right, top)
        self.vao.render(moderngl.TRIANGLE_STRIP, vertices=4)
        self.ctx.enable_only(moderngl.NOTHING)
