"""The GL renderer's building blocks: shader sources with includes and defines, and a
template mesh drawn instanced by one program."""

import moderngl
import numpy as np

from clapview import shipped


def load_shader(name):
    """A shader's source from the shipped shaders/ folder, each `#include "file"` line
    replaced by that file's text (GLSL has no includes of its own). "file#NAME" defines
    NAME after the #version line: one source serves two variants."""
    name, *defines = name.split("#")
    lines = (shipped.folder("shaders") / name).read_text().splitlines()
    if defines:
        lines[1:1] = [f"#define {define}" for define in defines]
    return "\n".join(load_shader(line.split('"')[1]) if line.startswith("#include ") else line
                     for line in lines) + "\n"


class InstancedMesh:
    """One template mesh drawn by one program, with its own per-instance buffer."""

    def __init__(self, ctx, program, template, template_format, template_names,
                 instance_format, instance_names, instance_floats, max_instances):
        vertices, indices = template
        self.instances = ctx.buffer(reserve=max_instances * instance_floats * 4, dynamic=True)
        self.vao = ctx.vertex_array(program,
                                    [(ctx.buffer(vertices), template_format, *template_names),
                                     (self.instances, instance_format, *instance_names)],
                                    index_buffer=ctx.buffer(indices))

    def draw(self, rows):
        self.draw_data(np.ascontiguousarray(rows, dtype="f4").tobytes(), len(rows))

    def draw_data(self, data, count):
        """Draw `count` instances whose rows are `data` (float32 bytes)."""
        self.instances.write(data)
        self.vao.render(moderngl.TRIANGLES, instances=count)
