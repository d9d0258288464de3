"""`clapview motion-export`: the figure's motion as markers for animation and biomechanics
tools: frames x markers x 3 as NPZ or CSV, a C3D file (ezc3d) for motion-capture
pipelines, or a BVH skeleton with each frame's joint rotations for animation tools.

The markers are the figure's joints as the model poses them (clapview/model/body.py): both
shoulders (fixed), elbows, wrist joints (the forearm axis's end) and palm centres (the wrist
targets W of paper eq. 1-3). The model's units are shoulder widths in the paper's
left-handed frame (x anterior, y superior, z toward the figure's left); the export is in
millimetres in the right-handed, Z-up frame motion capture uses (X anterior, Y toward the
figure's left, Z superior: X = x, Y = z, Z = y), one shoulder width being
`shoulder_width_mm` (379 mm by default: the biacromial breadth of AIST's young Japanese
adult men that the body's proportions come from, SPEC section 2)."""

import io
import os

import numpy as np

from clapview.errors import ClapviewError
from clapview.files import CsvWriter

FORMATS = ("npz", "csv", "c3d", "bvh", "gltf")
SHOULDER_WIDTH_MM = 379.0
MARKERS = ("L_SHOULDER", "R_SHOULDER", "L_ELBOW", "R_ELBOW", "L_WRIST", "R_WRIST",
           "L_PALM", "R_PALM")
FRAME = "right-handed, Z up: X anterior, Y toward the figure's left, Z superior"


HEAD_MARKER = "HEAD"  # the head's centre, after MARKERS where the motion turns the head


def marker_names(clap_schedule):
    """The markers of a schedule's motion: MARKERS, and HEAD where the head turns."""
    return MARKERS + ((HEAD_MARKER,) if clap_schedule.motion.head is not None else ())


def markers(clap_schedule, frames, fps, shoulder_width_mm=SHOULDER_WIDTH_MM):
    """(frames, markers, 3) positions of marker_names(clap_schedule) in mm, the export's
    frame, for frame numbers `frames` at `fps`."""
    from clapview.model import motion

    pose = motion.motion_at(clap_schedule, motion.frame_times(frames, fps)).pose
    count = len(frames)
    head = [pose.head_centres] if pose.head is not None else []
    paper = np.stack([np.broadcast_to(pose.shoulders[0], (count, 3)),
                      np.broadcast_to(pose.shoulders[1], (count, 3)),
                      pose.elbows[:, 0], pose.elbows[:, 1],
                      pose.wrist_joints[:, 0], pose.wrist_joints[:, 1],
                      pose.wrists[:, 0], pose.wrists[:, 1]] + head, axis=1)
    return paper[..., [0, 2, 1]] * shoulder_width_mm  # (x, y, z) -> (x, z, y), mm


def export_bytes(points, fps, fmt, describe="", names=MARKERS):
    """The file of `points` (frames, markers, 3) of markers `names` in `fmt` (npz, csv),
    as bytes."""
    if fmt == "npz":
        buffer = io.BytesIO()
        np.savez(buffer, points=points, names=np.array(names), fps=np.float64(fps),
                 times=np.arange(len(points)) / fps, units=np.array("mm"),
                 frame=np.array(FRAME), description=np.array(describe))
        return buffer.getvalue()
    if fmt == "csv":
        text = io.StringIO()
        writer = CsvWriter(text, lineterminator="\n")
        writer.writerow(["frame", "time"] + [f"{m}_{axis}" for m in names for axis in "XYZ"])
        for k, frame in enumerate(points):
            writer.writerow([k, repr(k / fps)] + [repr(float(v)) for v in frame.ravel()])
        return text.getvalue().encode()
    raise ClapviewError(f"{fmt!r} is not a byte format ({', '.join(FORMATS)})")


def write_c3d(points, fps, out, describe="", names=MARKERS):
    """A C3D file of `points` (frames, markers, 3) of markers `names` at `fps`, through
    ezc3d; written beside `out` and renamed into place."""
    import ezc3d

    from clapview.files import temporary_beside, write_failure

    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [float(fps)]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = list(names)
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    c3d["parameters"]["POINT"]["DESCRIPTIONS"]["value"] = [describe[:60]] * len(names)
    data = np.ones((4, len(names), len(points)))
    data[:3] = points.transpose(2, 1, 0)
    c3d["data"]["points"] = data
    temporary = temporary_beside(out, ".c3d")
    try:
        c3d.write(str(temporary))
        os.replace(temporary, out)
    except OSError as error:
        raise write_failure(error, out, "C3D file") from None
    except RuntimeError as error:  # ezc3d's own failures
        raise ClapviewError(f"cannot write the C3D file {out}: {error}") from None
    finally:
        temporary.unlink(missing_ok=True)


# BVH: Y up (its usual frame), right-handed, the figure facing +Z: X toward the figure's
# left, Y superior, Z anterior (X = z, Y = y, Z = x of the paper's frame), in mm. The
# skeleton: a fixed Chest root at the shoulders' midpoint; per side Shoulder -> Elbow ->
# Wrist -> the palm's centre (an End Site); Neck -> the head's centre. Its rest pose is the
# first frame's; each joint's rotation is the shortest turn from its bone's rest direction
# to where the bone points in that frame (in its parent's frame), so the joints' positions
# are the model's exactly (twist about a bone, which no marker shows, is left at none).
BVH_CHANNELS = "Zrotation Xrotation Yrotation"  # intrinsic Z, X, Y: R = Rz Rx Ry
BVH_FRAME = "right-handed, Y up: X toward the figure's left, Y superior, Z anterior"


def _turn(rest, now):
    """Rotations (scipy) taking the directions `rest` to `now` (both (frames, 3)) by the
    shortest arc."""
    from scipy.spatial.transform import Rotation

    a = rest / np.linalg.norm(rest, axis=-1, keepdims=True)
    b = now / np.linalg.norm(now, axis=-1, keepdims=True)
    axis = np.cross(a, b)
    sine = np.linalg.norm(axis, axis=-1)
    angle = np.arctan2(sine, np.einsum("ij,ij->i", a, b))
    safe = np.where(sine[:, None] > 1e-15, axis / np.maximum(sine, 1e-300)[:, None], 0.0)
    return Rotation.from_rotvec(safe * angle[:, None])


def bvh_text(clap_schedule, frames, fps, shoulder_width_mm=SHOULDER_WIDTH_MM):
    """The BVH file of the figure's motion over frame numbers `frames` at `fps`."""
    from clapview.model import motion
    from clapview.scene.scene import to_right_handed

    pose = motion.motion_at(clap_schedule, motion.frame_times(frames, fps)).pose
    to_bvh = (lambda p: to_right_handed(p) * shoulder_width_mm)
    count = len(frames)
    neck_points, head_points = pose.neck_and_head_points()
    neck_base, head = neck_points[0, 0], head_points.mean(axis=1)
    lines = ["HIERARCHY", "ROOT Chest", "{", "  OFFSET 0 0 0",
             "  CHANNELS 6 Xposition Yposition Zposition " + BVH_CHANNELS]
    columns = [np.zeros((count, 6))]
    for k, side in ((0, "L"), (1, "R")):
        shoulder = to_bvh(pose.shoulders[k])
        elbow, wrist, palm = (to_bvh(p[:, k]) for p in (pose.elbows, pose.wrist_joints,
                                                         pose.wrists))
        upper, fore, hand = elbow - shoulder, wrist - elbow, palm - wrist
        turn_shoulder = _turn(np.broadcast_to(upper[0], upper.shape), upper)
        fore_local = turn_shoulder.inv().apply(fore)
        turn_elbow = _turn(np.broadcast_to(fore[0], fore.shape), fore_local)
        hand_local = (turn_shoulder * turn_elbow).inv().apply(hand)
        turn_wrist = _turn(np.broadcast_to(hand[0], hand.shape), hand_local)
        offsets = (shoulder, upper[0], fore[0])
        for depth, (name, offset) in enumerate(zip(("Shoulder", "Elbow", "Wrist"), offsets)):
            pad = "  " * (depth + 1)
            lines += [f"{pad}JOINT {side}_{name}", f"{pad}{{", f"{pad}  OFFSET " +
                      " ".join(map(repr, map(float, offset))), f"{pad}  CHANNELS 3 " +
                      BVH_CHANNELS]
        lines += ["        End Site", "        {", "          OFFSET " +
                  " ".join(map(repr, map(float, hand[0]))), "        }"]
        lines += ["      }", "    }", "  }"]
        columns += [t.as_euler("ZXY", degrees=True)
                    for t in (turn_shoulder, turn_elbow, turn_wrist)]
    neck = to_bvh(neck_base)
    reach = to_bvh(head) - neck  # (frames, 3): the neck's base to the head's centre
    lines += ["  JOINT Neck", "  {", "    OFFSET " + " ".join(map(repr, map(float, neck))),
              "    CHANNELS 3 " + BVH_CHANNELS, "    End Site", "    {",
              "      OFFSET " + " ".join(map(repr, map(float, reach[0]))),
              "    }", "  }", "}"]
    columns.append(_turn(np.broadcast_to(reach[0], reach.shape), reach)
                   .as_euler("ZXY", degrees=True))
    values = np.concatenate(columns, axis=1)
    lines += ["MOTION", f"Frames: {count}", f"Frame Time: {1 / fps!r}"]
    lines += [" ".join(map(repr, row)) for row in values.tolist()]
    return ("\n".join(lines) + "\n").encode()


# glTF 2.0 (binary .glb): glTF's frame is BVH's (right-handed, Y up, the asset facing +Z) and
# its unit the metre. One node per part of the figure with its own mesh (capsules as tapered
# capsules along the node's +Y from its origin; the torso and hands as rounded boxes about
# theirs) and colour; the moving parts (upper arms, forearms, hands) animated by their
# translation and rotation sampled at every frame (LINEAR between samples).
CAPSULE_SEGMENTS, CAPSULE_RINGS, BOX_STEPS = 24, 8, 8


def _linear(colour):
    """An sRGB colour (as the renderer writes it) in glTF's linear base colour."""
    c = np.asarray(colour, dtype=float)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def capsule_mesh(length, start_radius, end_radius):
    """(positions, normals, indices) of a capsule from the origin along +Y: a hemisphere
    of start_radius, a cone to end_radius at `length`, a hemisphere there."""
    rings = []  # (y of the ring's centre, radius of the ring, the normal's y, its xz part)
    for k in range(CAPSULE_RINGS + 1):  # the start's cap, pole to equator
        a = -np.pi / 2 + np.pi / 2 * k / CAPSULE_RINGS
        rings.append((start_radius * np.sin(a), start_radius * np.cos(a), np.sin(a), np.cos(a)))
    for k in range(CAPSULE_RINGS + 1):  # the end's cap, equator to pole
        a = np.pi / 2 * k / CAPSULE_RINGS
        rings.append((length + end_radius * np.sin(a), end_radius * np.cos(a), np.sin(a),
                      np.cos(a)))
    around = np.linspace(0, 2 * np.pi, CAPSULE_SEGMENTS, endpoint=False)
    positions, normals = [], []
    for y, radius, ny, nxz in rings:
        for t in around:
            positions.append((radius * np.cos(t), y, radius * np.sin(t)))
            normals.append((nxz * np.cos(t), ny, nxz * np.sin(t)))
    indices = []
    for r in range(len(rings) - 1):
        for k in range(CAPSULE_SEGMENTS):
            a, b = r * CAPSULE_SEGMENTS + k, r * CAPSULE_SEGMENTS + (k + 1) % CAPSULE_SEGMENTS
            c, d = a + CAPSULE_SEGMENTS, b + CAPSULE_SEGMENTS
            indices += [a, c, b, b, c, d]
    return np.array(positions), np.array(normals), np.array(indices)


def box_mesh(half_extents, corner_radius):
    """(positions, normals, indices) of a box of `half_extents` with rounded edges and
    corners of `corner_radius`, about the origin."""
    half = np.asarray(half_extents, dtype=float)
    inner = half - corner_radius
    grid = np.linspace(-1, 1, BOX_STEPS + 1)
    positions, normals, indices = [], [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            u, v = [a for a in range(3) if a != axis]
            first = len(positions)
            for gu in grid:
                for gv in grid:
                    q = np.zeros(3)
                    q[axis], q[u], q[v] = sign, gu, gv
                    on_box = q * half
                    core = np.clip(on_box, -inner, inner)
                    out = (on_box - core) / np.linalg.norm(on_box - core)
                    positions.append(core + corner_radius * out)
                    normals.append(out)
            n = BOX_STEPS + 1
            for i in range(BOX_STEPS):
                for j in range(BOX_STEPS):
                    a, b, c, d = (first + i * n + j, first + (i + 1) * n + j,
                                  first + i * n + j + 1, first + (i + 1) * n + j + 1)
                    # wound counter-clockwise seen from outside (u x v is +axis, or -axis)
                    right_handed = np.cross(np.eye(3)[u], np.eye(3)[v])[axis] * sign > 0
                    indices += [a, b, d, a, d, c] if right_handed else [a, d, b, a, c, d]
    return np.array(positions), np.array(normals), np.array(indices)


def part_motion(clap_schedule, frames, fps, scale):
    """Each part's mesh and its (frames, 3) translations and (frames, 4) rotations (x, y,
    z, w quaternions) in glTF's frame, metres: {name: (mesh, translations, rotations,
    colour)}."""
    from scipy.spatial.transform import Rotation

    from clapview.model import motion
    from clapview.scene.scene import PART_COLOURS, StimulusScenes, to_right_handed

    figure = StimulusScenes(clap_schedule).figure(motion.frame_times(frames, fps))
    colours = {**PART_COLOURS, **figure.colours}
    parts = {}
    caps = figure.capsules
    for k, name in enumerate(caps.names):
        start = to_right_handed(caps.starts[:, k]) * scale
        bone = to_right_handed(caps.ends[:, k]) * scale - start
        length = float(np.linalg.norm(bone[0]))
        turn = _turn(np.broadcast_to([0.0, 1.0, 0.0], bone.shape), bone)
        mesh = capsule_mesh(length, caps.start_radii[k] * scale, caps.end_radii[k] * scale)
        parts[name] = (mesh, start, turn.as_quat(), colours[name])
    slabs = figure.slabs
    swap = np.eye(3)[[2, 1, 0]]  # the paper's frame to glTF's (a reflection: P R P^T)
    for k, name in enumerate(slabs.names):
        axes = slabs.axes[:, k]  # rows: the slab's axes in the paper's frame
        turn = Rotation.from_matrix(swap @ np.swapaxes(axes, -1, -2) @ swap.T)
        mesh = box_mesh(to_right_handed(slabs.half_extents[k]) * scale,
                        slabs.corner_radii[k] * scale)
        parts[name] = (mesh, to_right_handed(slabs.centers[:, k]) * scale, turn.as_quat(),
                       colours[name])
    return parts


def gltf_bytes(clap_schedule, frames, fps, shoulder_width_mm=SHOULDER_WIDTH_MM):
    """The binary glTF (.glb) of the figure and its motion over `frames` at `fps`."""
    import pygltflib as g

    parts = part_motion(clap_schedule, frames, fps, shoulder_width_mm / 1000)
    blob, views, accessors = bytearray(), [], []

    def add(array, kind, component, target=None, bounds=False):
        data = np.ascontiguousarray(array, dtype=np.uint32 if component == g.UNSIGNED_INT
                                    else np.float32)
        while len(blob) % 4:
            blob.append(0)
        views.append(g.BufferView(buffer=0, byteOffset=len(blob), byteLength=data.nbytes,
                                  target=target))
        blob.extend(data.tobytes())
        flat = data.reshape(len(data), -1)
        accessors.append(g.Accessor(
            bufferView=len(views) - 1, componentType=component, count=len(data), type=kind,
            min=flat.min(axis=0).tolist() if bounds else None,
            max=flat.max(axis=0).tolist() if bounds else None))
        return len(accessors) - 1

    times = add(np.asarray(frames, dtype=float) / fps, g.SCALAR, g.FLOAT, bounds=True)
    nodes, meshes, materials, channels, samplers = [], [], [], [], []
    for name, ((positions, normals, indices), moves, turns, colour) in parts.items():
        materials.append(g.Material(name=name, pbrMetallicRoughness=g.PbrMetallicRoughness(
            baseColorFactor=[*map(float, _linear(colour)), 1.0], metallicFactor=0.0,
            roughnessFactor=0.8)))
        primitive = g.Primitive(
            attributes=g.Attributes(
                POSITION=add(positions, g.VEC3, g.FLOAT, g.ARRAY_BUFFER, bounds=True),
                NORMAL=add(normals, g.VEC3, g.FLOAT, g.ARRAY_BUFFER)),
            indices=add(indices, g.SCALAR, g.UNSIGNED_INT, g.ELEMENT_ARRAY_BUFFER),
            material=len(materials) - 1)
        meshes.append(g.Mesh(name=name, primitives=[primitive]))
        nodes.append(g.Node(name=name, mesh=len(meshes) - 1,
                            translation=[float(v) for v in moves[0]],
                            rotation=[float(v) for v in turns[0]]))
        if np.ptp(moves, axis=0).max() > 0 or np.ptp(turns, axis=0).max() > 0:
            for path, values, kind in (("translation", moves, g.VEC3),
                                       ("rotation", turns, g.VEC4)):
                samplers.append(g.AnimationSampler(input=times, output=add(values, kind,
                                                                           g.FLOAT)))
                channels.append(g.AnimationChannel(sampler=len(samplers) - 1, target=g.
                                                   AnimationChannelTarget(node=len(nodes) - 1,
                                                                          path=path)))
    root = g.Node(name="clapview figure", children=list(range(len(nodes))))
    gltf = g.GLTF2(asset=g.Asset(version="2.0", generator="clapview"), scene=0,
                   scenes=[g.Scene(nodes=[len(nodes)])], nodes=nodes + [root], meshes=meshes,
                   materials=materials, accessors=accessors, bufferViews=views,
                   buffers=[g.Buffer(byteLength=len(blob))],
                   animations=[g.Animation(name=clap_schedule.motion.name, samplers=samplers,
                                           channels=channels)])
    gltf.set_binary_blob(bytes(blob))
    return b"".join(gltf.save_to_bytes())
