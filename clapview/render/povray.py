"""The POV-Ray reference renderer: a Scene written as a self-contained .pov file and traced
by the `povray` command line (SPEC section 7). The only module that runs subprocesses.

POV-Ray's frame is left-handed like the paper's, so Scene coordinates go in unchanged; its
camera angle is horizontal, derived here from the GL camera's vertical field of view.
"""

import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from clapview.errors import ClapviewError

INSTALL_HINT = "install POV-Ray 3.7 (Debian: apt-get install povray)"


def _vector(values):
    return "<" + ", ".join(f"{float(v):.9g}" for v in values) + ">"


def _colour(values):
    return "rgb " + _vector(values)


def horizontal_angle_deg(camera, width, height):
    """POV-Ray's `angle`: the horizontal field of view matching the GL camera's vertical one."""
    vertical = np.radians(camera.fov_y_for(width, height))
    return float(np.degrees(2 * np.arctan(np.tan(vertical / 2) * width / height)))


def camera_basis(camera):
    """POV-Ray's look_at camera in the left-handed frame: unit right, up and direction."""
    location = np.array(camera.position, dtype=np.float64)
    direction = np.array(camera.target, dtype=np.float64) - location
    direction /= np.linalg.norm(direction)
    sky = np.array(camera.up, dtype=np.float64)
    right = np.cross(sky, direction)  # left-handed: up x direction points right
    right /= np.linalg.norm(right)
    up = np.cross(direction, right)
    return location, right, up, direction


def project(camera, points, width, height):
    """Pixel coordinates (x right, y down, pixel centres at +0.5) where POV-Ray's camera
    of this Scene puts paper-frame points: a pinhole whose image plane spans the
    horizontal `angle` across `width` pixels, with square pixels."""
    location, right, up, direction = camera_basis(camera)
    offsets = np.asarray(points, dtype=np.float64) - location
    depth = offsets @ direction
    half_width = np.tan(np.radians(horizontal_angle_deg(camera, width, height)) / 2)
    screen_x = (offsets @ right) / depth / half_width  # -1 .. 1 across the width
    screen_y = (offsets @ up) / depth / half_width * width / height
    return np.stack([(screen_x + 1) / 2 * width, (1 - screen_y) / 2 * height], axis=-1)


def _capsule(row, colour, finish):
    """A tapered capsule as two spheres and the cone tangent to both (their exact hull)."""
    start, start_radius, end, end_radius = row[0:3], row[3], row[4:7], row[7]
    axis = end - start
    length = np.linalg.norm(axis)
    texture = f"pigment {{ {_colour(colour)} }} finish {{ {finish} }}"
    parts = [f"sphere {{ {_vector(start)}, {start_radius:.9g} }}",
             f"sphere {{ {_vector(end)}, {end_radius:.9g} }}"]
    if length > 1e-9:
        unit = axis / length
        sine = np.clip((start_radius - end_radius) / length, -1.0, 1.0)
        cosine = np.sqrt(1 - sine * sine)
        # the tangent circles sit where the hull leaves each sphere
        base, top = start + unit * start_radius * sine, end + unit * end_radius * sine
        if cosine > 1e-9:
            parts.append(f"cone {{ {_vector(base)}, {start_radius * cosine:.9g}, "
                         f"{_vector(top)}, {end_radius * cosine:.9g} }}")
    return "union { " + " ".join(parts) + f" {texture} }}"


def _slab(centre, axes, half, radius, colour, finish):
    """A rounded box: three boxes, twelve edge cylinders and eight corner spheres around
    the core box, then the box's axes and centre as a matrix."""
    core = np.asarray(half) - radius
    parts = []
    for axis in range(3):
        grown = core.copy()
        grown[axis] += radius
        parts.append(f"box {{ {_vector(-grown)}, {_vector(grown)} }}")
    signs = [-1.0, 1.0]
    for sx in signs:
        for sy in signs:
            for sz in signs:
                parts.append(f"sphere {{ {_vector(core * [sx, sy, sz])}, {radius:.9g} }}")
    for axis in range(3):
        others = [a for a in range(3) if a != axis]
        for s1 in signs:
            for s2 in signs:
                low, high = core.copy(), core.copy()
                low[axis], high[axis] = -core[axis], core[axis]
                low[others[0]] = high[others[0]] = s1 * core[others[0]]
                low[others[1]] = high[others[1]] = s2 * core[others[1]]
                if np.linalg.norm(high - low) > 1e-9:
                    parts.append(f"cylinder {{ {_vector(low)}, {_vector(high)}, {radius:.9g} }}")
    matrix = ", ".join(f"{v:.9g}" for v in (*np.asarray(axes).reshape(-1), *centre))
    texture = f"pigment {{ {_colour(colour)} }} finish {{ {finish} }}"
    return "union { " + " ".join(parts) + f" matrix <{matrix}> {texture} }}"


def scene_to_pov(scene, width, height):
    """A self-contained POV-Ray 3.7 scene for one Scene at this image size.

    Light as in the GL renderer: one shadowless parallel light plus ambient, Lambertian
    (no highlights), colours in linear space (assumed_gamma 1, PNG written with gamma 1).
    """
    light = scene.light
    finish = f"ambient {light.ambient:.9g} diffuse {light.diffuse:.9g} specular 0 phong 0"
    towards_light = -light.unit_direction()
    lines = [
        "// clapview reference frame (Yamada, Sato, Asoh hand-clapping figure)",
        "#version 3.7;",
        "global_settings { assumed_gamma 1.0 ambient_light rgb <1, 1, 1> }",
        f"background {{ {_colour(scene.background)} }}",
        "camera { perspective",
        f"  location {_vector(scene.camera.position)}",
        f"  sky {_vector(scene.camera.up)} up y right x * {width / height:.9g}",
        f"  angle {horizontal_angle_deg(scene.camera, width, height):.9g}",
        f"  look_at {_vector(scene.camera.target)} }}",
        f"light_source {{ {_vector(towards_light * 100)} color rgb <1, 1, 1> "
        f"parallel point_at <0, 0, 0> shadowless }}",
    ]
    for row, colour in zip(scene.capsules, scene.capsule_colours):
        lines.append(_capsule(row, colour, finish))
    for centre, axes, half, radius, colour in zip(
            scene.slab_centres, scene.slab_axes, scene.slab_half_extents,
            scene.slab_corner_radii, scene.slab_colours):
        lines.append(_slab(centre, axes, half, radius, colour, finish))
    return "\n".join(lines) + "\n"


def povray_executable():
    executable = shutil.which("povray")
    if executable is None:
        raise ClapviewError(f"povray is not on PATH: {INSTALL_HINT}")
    return executable


def _error_text(result):
    """POV-Ray's own error lines (with their continuation lines), on one line."""
    lines = (result.stderr + result.stdout).splitlines()
    picked = []
    for i, line in enumerate(lines):
        if "error" in line.lower() and "povray.conf" not in line:
            picked.append(line.strip())
            while i + 1 < len(lines) and lines[i + 1].startswith(" ") and lines[i + 1].strip():
                i += 1
                picked[-1] += " " + lines[i].strip()
    return " / ".join(picked) or f"exit code {result.returncode}"


def trace(source, width, height, antialias=0.3, threads=None):
    """Trace POV-Ray source text into PNG bytes. Each trace works in a temporary folder of
    its own, so parallel traces never collide and nothing half-written survives a failure;
    POV-Ray's own message is passed on when it fails."""
    executable = povray_executable()
    with tempfile.TemporaryDirectory(prefix="clapview-pov-") as folder:
        (Path(folder) / "frame.pov").write_text(source)
        image = Path(folder) / "frame.png"
        command = [executable, "+Iframe.pov", "+Oframe.png", f"+W{width}", f"+H{height}",
                   "+FN", "-D", "-V", "File_Gamma=1.0", "Output_Alpha=off"]
        if antialias:
            command += [f"+A{antialias:g}", "+AM2", "+R3"]
        if threads:
            command.append(f"+WT{threads}")
        try:
            result = subprocess.run(command, cwd=folder, capture_output=True, text=True,
                                    timeout=600)
        except subprocess.TimeoutExpired:
            raise ClapviewError("povray took over 10 minutes on one frame") from None
        if result.returncode != 0 or not image.exists():
            raise ClapviewError(f"povray failed: {_error_text(result)}")
        return image.read_bytes()


def render_png(scene, width, height, antialias=0.3, threads=None):
    """Trace one Scene at width x height; returns the PNG's bytes."""
    return trace(scene_to_pov(scene, width, height), width, height, antialias, threads)
