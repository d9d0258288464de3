"""The GL renderer: draws Scenes with moderngl (OpenGL 3.3 core), nothing else.

Live, exported and test frames all run this code: a Scene is drawn into a multisampled
target confined to the figure's screen box, resolved and composited into a single-sample
frame by a shader (SPEC section 12: on a software rasterizer the cost is per pixel, so
anti-aliasing the whole frame would not fit a 75 Hz refresh). The window only presents the
frame.
"""

import os
from importlib import resources

import moderngl
import numpy as np

from clapview.errors import ClapviewError
from clapview.scene import crop_matrix, screen_box, to_right_handed

CAPSULE_AROUND = 32  # template segments around the axis (SPEC section 12's figure)
CAPSULE_LATITUDES = 9  # latitude rows per cap: 18 in all
SLAB_STEPS = 4  # rounded-corner steps of the slab template per face edge
DEFAULT_SAMPLES = 4
BOX_STEP = 64  # the multisampled target grows in steps of this many pixels


def create_context(window=False):
    """The one place a GL context is made: the current window's, or a headless one.

    Headless tries EGL (Mesa's llvmpipe where there is no GPU), then GLX on $DISPLAY.
    glcontext, moderngl's loader, has no OSMesa backend on Linux, so it is not tried.
    """
    if window:
        attempts = [dict()]
    else:
        attempts = [dict(standalone=True, backend="egl")]
        if os.environ.get("DISPLAY"):
            attempts.append(dict(standalone=True))
    problems = []
    for options in attempts:
        try:
            ctx = moderngl.create_context(require=330, **options)
        except Exception as error:  # glcontext raises bare Exceptions with the driver's text
            problems.append(f"{options.get('backend', 'x11')}: {str(error).splitlines()[0]}")
            continue
        return ctx
    raise ClapviewError(
        "no OpenGL 3.3 context could be created (" + "; ".join(problems) + "); install "
        "Mesa's EGL and drivers (Debian: libegl1 libgl1-mesa-dri) or run under a display"
    )


def parse_size(text):
    """'1280x1024' -> (1280, 1024)."""
    try:
        width, height = (int(part) for part in text.lower().split("x"))
    except ValueError:
        raise ClapviewError(f"a size is WIDTHxHEIGHT in pixels, e.g. 1280x1024, got {text!r}")
    if width <= 0 or height <= 0:
        raise ClapviewError(f"a size must be positive, got {text!r}")
    return width, height


def _shader(name):
    return (resources.files("clapview") / "shaders" / name).read_text()


def capsule_template():
    """(uv, cap) per vertex and triangle indices of the capsule template grid."""
    rows = []
    for cap in (0.0, 1.0):
        for row in range(CAPSULE_LATITUDES):
            rows.append((row / (CAPSULE_LATITUDES - 1), cap))
    vertices = [(column / CAPSULE_AROUND, u, cap)
                for u, cap in rows for column in range(CAPSULE_AROUND)]
    indices = []
    for r in range(len(rows) - 1):
        for c in range(CAPSULE_AROUND):
            a = r * CAPSULE_AROUND + c
            b = r * CAPSULE_AROUND + (c + 1) % CAPSULE_AROUND
            above_a, above_b = a + CAPSULE_AROUND, b + CAPSULE_AROUND
            indices += [a, b, above_b, a, above_b, above_a]
    return np.array(vertices, dtype="f4"), np.array(indices, dtype="i4")


def slab_template():
    """(normal, sign) per vertex and triangle indices of the rounded-box template.

    Each cube face is a grid whose middle row and column are doubled (once per sign), so
    the strip between them is the flat part of the face and the rest rounds the edges.
    """
    steps = np.linspace(-1, 1, 2 * SLAB_STEPS + 1)
    coordinates = np.concatenate([steps[:SLAB_STEPS + 1], steps[SLAB_STEPS:]])
    signs = np.concatenate([-np.ones(SLAB_STEPS + 1), np.ones(SLAB_STEPS + 1)])
    size = len(coordinates)
    vertices, indices = [], []
    for axis in range(3):
        for face_sign in (-1.0, 1.0):
            u_axis, v_axis = [a for a in range(3) if a != axis]
            if np.cross(np.eye(3)[u_axis], np.eye(3)[v_axis])[axis] * face_sign < 0:
                u_axis, v_axis = v_axis, u_axis  # counter-clockwise seen from outside
            base = len(vertices)
            for i in range(size):
                for j in range(size):
                    cube = np.zeros(3)
                    cube[axis], cube[u_axis], cube[v_axis] = face_sign, coordinates[i], coordinates[j]
                    # round only where the grid leaves the flat middle of the face
                    sign = np.zeros(3)
                    sign[axis], sign[u_axis], sign[v_axis] = face_sign, signs[i], signs[j]
                    normal = cube / np.linalg.norm(cube)
                    vertices.append((*normal, *sign))
            for i in range(size - 1):
                for j in range(size - 1):
                    a = base + i * size + j
                    indices += [a, a + size, a + size + 1, a, a + size + 1, a + 1]
    return np.array(vertices, dtype="f4"), np.array(indices, dtype="i4")


def _right_handed_axes(axes):
    """Box axes in the right-handed frame, the third flipped where the swap mirrored them
    (a box is symmetric, and a right-handed triple keeps the template's winding)."""
    converted = to_right_handed(axes).copy()
    mirrored = np.linalg.det(converted) < 0
    converted[mirrored, 2] *= -1
    return converted


class GLRenderer:
    """Draws one Scene, or four in 2x2, into a single-sample RGBA8 frame of a given size."""

    MAX_CAPSULES = 64
    MAX_SLABS = 16

    def __init__(self, ctx, size, samples=DEFAULT_SAMPLES):
        self.ctx = ctx
        limit = min(ctx.info["GL_MAX_RENDERBUFFER_SIZE"], ctx.info["GL_MAX_TEXTURE_SIZE"],
                    *ctx.info["GL_MAX_VIEWPORT_DIMS"])
        if max(size) > limit:
            raise ClapviewError(f"size {size[0]}x{size[1]} is over this driver's limit of {limit}")
        self.size = tuple(size)
        self.samples = min(samples, ctx.max_samples) if samples > 1 else 0
        if self.samples < 2:
            self.samples = 0  # the driver offers no multisampling: draw straight into the frame
        self.renderer_name = ctx.info["GL_RENDERER"]
        self.frame = ctx.framebuffer(
            color_attachments=[ctx.renderbuffer(self.size, 4)],
            depth_attachment=None if self.samples else ctx.depth_renderbuffer(self.size),
        )
        lit = _shader("lit.frag")
        self.capsule_program = ctx.program(vertex_shader=_shader("capsule.vert"),
                                           fragment_shader=lit)
        self.slab_program = ctx.program(vertex_shader=_shader("slab.vert"), fragment_shader=lit)
        self.resolve_program = ctx.program(vertex_shader=_shader("resolve.vert"),
                                           fragment_shader=_shader("resolve.frag"))
        self.capsule_instances = ctx.buffer(reserve=self.MAX_CAPSULES * 11 * 4, dynamic=True)
        self.slab_instances = ctx.buffer(reserve=self.MAX_SLABS * 19 * 4, dynamic=True)
        vertices, indices = capsule_template()
        self.capsule_vao = ctx.vertex_array(
            self.capsule_program,
            [(ctx.buffer(vertices), "2f 1f", "template_uv", "template_cap"),
             (self.capsule_instances, "4f 4f 3f/i", "start_radius", "end_radius", "colour")],
            index_buffer=ctx.buffer(indices),
        )
        vertices, indices = slab_template()
        self.slab_vao = ctx.vertex_array(
            self.slab_program,
            [(ctx.buffer(vertices), "3f 3f", "template_normal", "template_sign"),
             (self.slab_instances, "3f 3f 3f 3f 3f 1f 3f/i", "centre", "axis0", "axis1",
              "axis2", "half_extent", "corner_radius", "colour")],
            index_buffer=ctx.buffer(indices),
        )
        self.resolve_vao = ctx.vertex_array(self.resolve_program, [])
        self._multisampled = ()  # (framebuffer, colour texture, depth), made on first use

    def _multisampled_target(self, box_size):
        """A multisampled target at least box_size, grown in 64-pixel steps and reused, so
        the figure box changing from frame to frame rarely reallocates."""
        current = self._multisampled[0].size if self._multisampled else (0, 0)
        if box_size[0] > current[0] or box_size[1] > current[1]:
            grown = tuple(max(c, -(-b // BOX_STEP) * BOX_STEP) for c, b in zip(current, box_size))
            if self._multisampled:
                for resource in self._multisampled:
                    resource.release()
            colour = self.ctx.texture(grown, 4, samples=self.samples)
            depth = self.ctx.depth_renderbuffer(grown, samples=self.samples)
            self._multisampled = (
                self.ctx.framebuffer(color_attachments=[colour], depth_attachment=depth),
                colour, depth)
        return self._multisampled[0], self._multisampled[1]

    def view_rects(self, count):
        """Viewports (x, y, w, h; GL's lower-left origin) for 1 view or 4 in reading order."""
        width, height = self.size
        if count == 1:
            return [(0, 0, width, height)]
        if count != 4:
            raise ClapviewError(f"a frame holds 1 view or 4 (2x2), not {count}")
        left, top = width // 2, height // 2
        right, bottom = width - left, height - top
        return [(0, bottom, left, top), (left, bottom, right, top),
                (0, 0, left, bottom), (left, 0, right, bottom)]

    def _upload(self, scene, view_projection):
        capsule_count, slab_count = len(scene.capsules), len(scene.slab_centres)
        if capsule_count > self.MAX_CAPSULES or slab_count > self.MAX_SLABS:
            raise ClapviewError("a scene holds more primitives than the renderer's buffers")
        capsules = np.empty((capsule_count, 11), dtype="f4")
        capsules[:, 0:3] = to_right_handed(scene.capsules[:, 0:3])
        capsules[:, 3] = scene.capsules[:, 3]
        capsules[:, 4:7] = to_right_handed(scene.capsules[:, 4:7])
        capsules[:, 7] = scene.capsules[:, 7]
        capsules[:, 8:11] = scene.capsule_colours
        self.capsule_instances.write(capsules.tobytes())
        slabs = np.empty((slab_count, 19), dtype="f4")
        slabs[:, 0:3] = to_right_handed(scene.slab_centres)
        slabs[:, 3:12] = _right_handed_axes(scene.slab_axes).reshape(slab_count, 9)
        slabs[:, 12:15] = scene.slab_half_extents  # along the box's own axes
        slabs[:, 15] = scene.slab_corner_radii
        slabs[:, 16:19] = scene.slab_colours
        self.slab_instances.write(slabs.tobytes())
        light = to_right_handed(scene.light.unit_direction()).astype("f4")
        matrix = view_projection.astype("f4").tobytes()
        for program in (self.capsule_program, self.slab_program):
            program["view_projection"].write(matrix)
            program["light_direction"].write(light.tobytes())
            program["diffuse"].value = scene.light.diffuse
            program["ambient"].value = scene.light.ambient
        return capsule_count, slab_count

    def _draw_figure(self, scene, view_projection):
        capsule_count, slab_count = self._upload(scene, view_projection)
        self.ctx.enable_only(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        self.capsule_vao.render(moderngl.TRIANGLES, instances=capsule_count)
        self.slab_vao.render(moderngl.TRIANGLES, instances=slab_count)

    def render(self, scenes):
        """Draw 1 or 4 Scenes (2x2 in reading order) into the frame; returns the frame.

        Per view: the figure's screen box is drawn multisampled into a target of the box's
        size (through a projection cropped to the box, so pixels keep their place on the
        view's grid), then resolved and composited into the frame by a shader.
        """
        rects = self.view_rects(len(scenes))
        self.ctx.enable_only(moderngl.NOTHING)
        self.frame.use()
        self.frame.scissor = None
        self.frame.viewport = (0, 0, *self.size)
        self.frame.clear(*scenes[0].background, 1.0, depth=1.0)  # one full clear: fast path
        for scene, (x, y, w, h) in zip(scenes, rects):
            if scene.background != scenes[0].background:
                self.frame.clear(*scene.background, 1.0, depth=1.0, viewport=(x, y, w, h))
            box = screen_box(scene, w, h)
            if box is None:
                continue
            x0, top, x1, bottom = box  # top-left origin; GL counts rows from the bottom
            box_w, box_h = x1 - x0, bottom - top
            box_origin = (x + x0, y + h - bottom)  # the box's lower-left pixel in the frame
            view_projection = scene.camera.view_projection(w / h) @ crop_matrix(box, w, h)
            if self.samples:
                target, colour = self._multisampled_target((box_w, box_h))
                target.use()
                target.scissor = None
                target.clear(*scene.background, 1.0, depth=1.0)  # whole target: fast path
                target.viewport = (0, 0, box_w, box_h)
                self._draw_figure(scene, view_projection)
                self.frame.use()
                self.frame.viewport = (*box_origin, box_w, box_h)
                self.ctx.enable_only(moderngl.NOTHING)
                colour.use(0)
                self.resolve_program["colour_samples"].value = 0
                self.resolve_program["samples"].value = self.samples
                self.resolve_program["view_origin"].value = box_origin
                self.resolve_vao.render(moderngl.TRIANGLE_STRIP, vertices=4)
            else:
                self.frame.viewport = (*box_origin, box_w, box_h)
                self._draw_figure(scene, view_projection)
        self.frame.viewport = (0, 0, *self.size)
        return self.frame

    def read_rgb(self):
        """The frame as an (height, width, 3) uint8 array, top row first."""
        data = self.frame.read(components=3, alignment=1)
        return np.frombuffer(data, dtype=np.uint8).reshape(self.size[1], self.size[0], 3)[::-1]
