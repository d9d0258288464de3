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

import csv
import io
import os

import numpy as np

from clapview.errors import ClapviewError

FORMATS = ("npz", "csv", "c3d", "bvh")
SHOULDER_WIDTH_MM = 379.0
MARKERS = ("L_SHOULDER", "R_SHOULDER", "L_ELBOW", "R_ELBOW", "L_WRIST", "R_WRIST",
           "L_PALM", "R_PALM")
FRAME = "right-handed, Z up: X anterior, Y toward the figure's left, Z superior"


def markers(clap_schedule, frames, fps, shoulder_width_mm=SHOULDER_WIDTH_MM):
    """(frames, markers, 3) marker positions in mm, the export's frame, for frame numbers
    `frames` at `fps`."""
    from clapview.model import motion

    pose = motion.motion_at(clap_schedule, motion.frame_times(frames, fps)).pose
    count = len(frames)
    paper = np.stack([np.broadcast_to(pose.shoulders[0], (count, 3)),
                      np.broadcast_to(pose.shoulders[1], (count, 3)),
                      pose.elbows[:, 0], pose.elbows[:, 1],
                      pose.wrist_joints[:, 0], pose.wrist_joints[:, 1],
                      pose.wrists[:, 0], pose.wrists[:, 1]], axis=1)
    return paper[..., [0, 2, 1]] * shoulder_width_mm  # (x, y, z) -> (x, z, y), mm


def export_bytes(points, fps, fmt, describe=""):
    """The file of `points` (frames, markers, 3) in `fmt` (npz, csv), as bytes."""
    if fmt == "npz":
        buffer = io.BytesIO()
        np.savez(buffer, points=points, names=np.array(MARKERS), fps=np.float64(fps),
                 times=np.arange(len(points)) / fps, units=np.array("mm"),
                 frame=np.array(FRAME), description=np.array(describe))
        return buffer.getvalue()
    if fmt == "csv":
        text = io.StringIO()
        writer = csv.writer(text, lineterminator="\n")
        writer.writerow(["frame", "time"] + [f"{m}_{axis}" for m in MARKERS for axis in "XYZ"])
        for k, frame in enumerate(points):
            writer.writerow([k, repr(k / fps)] + [repr(float(v)) for v in frame.ravel()])
        return text.getvalue().encode()
    raise ClapviewError(f"{fmt!r} is not a byte format ({', '.join(FORMATS)})")


def write_c3d(points, fps, out, describe=""):
    """A C3D file of `points` (frames, markers, 3) at `fps`, through ezc3d; written beside
    `out` and renamed into place."""
    import ezc3d

    from clapview.files import temporary_beside, write_failure

    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [float(fps)]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = list(MARKERS)
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    c3d["parameters"]["POINT"]["DESCRIPTIONS"]["value"] = [describe[:60]] * len(MARKERS)
    data = np.ones((4, len(MARKERS), len(points)))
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
    from clapview.model import body, motion

    pose = motion.motion_at(clap_schedule, motion.frame_times(frames, fps)).pose
    to_bvh = (lambda p: np.asarray(p)[..., [2, 1, 0]] * shoulder_width_mm)
    count = len(frames)
    neck_base, _, head = body.neck_and_head()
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
    lines += ["  JOINT Neck", "  {", "    OFFSET " + " ".join(map(repr, map(float, neck))),
              "    CHANNELS 3 " + BVH_CHANNELS, "    End Site", "    {",
              "      OFFSET " + " ".join(map(repr, map(float, to_bvh(head) - neck))),
              "    }", "  }", "}"]
    columns.append(np.zeros((count, 3)))
    values = np.concatenate(columns, axis=1)
    lines += ["MOTION", f"Frames: {count}", f"Frame Time: {1 / fps!r}"]
    lines += [" ".join(map(repr, row)) for row in values.tolist()]
    return ("\n".join(lines) + "\n").encode()
