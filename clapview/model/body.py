"""The figure: body dimensions, two-bone arm IK and the body's parts as primitives.

Units are shoulder widths; frame as the paper's: x anterior, y superior, z toward the
figure's left (SPEC section 2). Everything is vectorised over frames.
"""

from dataclasses import dataclass

import numpy as np

from clapview.model.schedule import PALM_HALF_THICKNESS


@dataclass(frozen=True)
class Body:
    """Dimensions relative to biacromial breadth (SPEC section 2, from AIST's data on young
    Japanese adult men; palm thickness from the paper). Torso, neck and head placement are
    clapview's own, chosen so that no part meets another in any frame."""

    upper_arm_length: float = 0.79  # AIST upper-arm length ~301 mm / 379 mm breadth
    forearm_length: float = 0.63  # ~240 mm
    hand_length: float = 0.48  # ~183-191 mm
    hand_breadth: float = 0.21  # ~82 mm
    palm_thickness: float = 2 * PALM_HALF_THICKNESS
    hand_corner_radius: float = 0.01  # below half the thickness, so the palm face is flat
    upper_arm_radius: float = 0.10  # arm circumference ~273 mm
    forearm_radius_elbow: float = 0.09
    forearm_radius_wrist: float = 0.06
    head_breadth: float = 0.41
    head_length: float = 0.47
    neck_base_height: float = 0.19
    neck_radius: float = 0.085
    # The torso is a rounded box behind the forearms: wrists are only 0.275 in front of
    # the shoulder line, so its front face stays at x = 0.03.
    torso_center: tuple = (-0.14, -0.36, 0.0)
    torso_half_extents: tuple = (0.17, 0.50, 0.36)
    torso_corner_radius: float = 0.14
    # Elbows hang down, out and slightly back (SPEC section 2).
    elbow_pole: tuple = (-0.3, -1.0, 0.6)
    # The forearm's axis ends at the wrist joint, set outward (+z on the left) from W so
    # that the forearm's skin (radius at the wrist) stays outside the palm plane z = 0.
    wrist_joint_clearance: float = 0.005

    @property
    def shoulders(self):
        """Shoulder joints S_L, S_R: fixed at z = +0.5 and -0.5 (SPEC section 2)."""
        return np.array([[0.0, 0.0, 0.5], [0.0, 0.0, -0.5]])

    @property
    def wrist_joint_offset(self):
        """|J - W| along z, from the palm's middle plane to the forearm's axis end."""
        return self.forearm_radius_wrist - self.palm_thickness / 2 + self.wrist_joint_clearance


DEFAULT_BODY = Body()
# the still neck and head, clapview's own placement: the neck's base and top (x, and y
# from neck_base_height), the head's sphere this far above the neck's top
NECK_BASE = (-0.07, -0.09)
NECK_TOP = (-0.05, 0.14)
HEAD_CLEARANCE = 0.01
CAPSULE_NAMES = ("neck", "head", "upper_arm_l", "upper_arm_r", "forearm_l", "forearm_r")
BODY_SLAB_NAMES = ("torso", "hand_l", "hand_r")  # then a motion's props
CLAP_PALM_AXES = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])  # the clap's palms face across z
IK_EPSILON = 1e-9


def _unit(vectors):
    return vectors / np.linalg.norm(vectors, axis=-1, keepdims=True)


def two_bone_ik(shoulder, wrist, upper_length, lower_length, pole):
    """Elbow positions by analytic two-bone IK (Tolani, Goswami, Badler 2000).

    d = |W - S| clamped to [|L1 - L2| + eps, L1 + L2 - eps], n = (W - S)/d,
    a = (L1^2 - L2^2 + d^2) / (2d), r = sqrt(L1^2 - a^2), E = S + a n + r u, with u the unit
    part of `pole` perpendicular to n. Where d is clamped the wrist is unreachable and the
    arm points at it; shapes broadcast (frames, 3).
    """
    offset = wrist - shoulder
    distance = np.linalg.norm(offset, axis=-1, keepdims=True)
    axis = offset / distance
    distance = np.clip(
        distance,
        abs(upper_length - lower_length) + IK_EPSILON,
        upper_length + lower_length - IK_EPSILON,
    )
    along = (upper_length**2 - lower_length**2 + distance**2) / (2 * distance)
    radius = np.sqrt(upper_length**2 - along**2)
    pole = np.broadcast_to(np.asarray(pole, dtype=np.float64), axis.shape)
    perpendicular = _unit(pole - np.sum(pole * axis, axis=-1, keepdims=True) * axis)
    return shoulder + along * axis + radius * perpendicular


@dataclass(frozen=True)
class Pose:
    """The figure's joints over frames; index 0 is the left side, 1 the right."""

    wrists: np.ndarray  # W_L, W_R: (frames, 2, 3), paper eq. 1-3
    wrist_joints: np.ndarray  # forearm axis ends (frames, 2, 3)
    elbows: np.ndarray  # (frames, 2, 3)
    shoulders: np.ndarray  # (2, 3)
    palm_axes: np.ndarray = None  # (2, 3): each hand slab's thickness axis; None: the clap's
    neck: np.ndarray = None  # (frames, 2, 3): the neck's base and top; None: still
    head: np.ndarray = None  # (frames, 2, 3): the ends of the head's capsule; None: still

    @property
    def head_centres(self):
        """(frames, 3): the middle of the head's capsule, where it moves (else None)."""
        return None if self.head is None else self.head.mean(axis=1)

    def neck_and_head_points(self, body=DEFAULT_BODY):
        """(neck, head), each (frames, 2, 3): moving, or the still ones of every frame."""
        if self.neck is not None:
            return self.neck, self.head
        base, top, back, front = neck_and_head_points(body)
        frames = len(self.wrists)
        return (np.broadcast_to(np.stack([base, top]), (frames, 2, 3)),
                np.broadcast_to(np.stack([back, front]), (frames, 2, 3)))


def rotate(points, pivot, axis, degrees):
    """Points (3,) or (frames, 3) turned by `degrees` (frames,) about the line through
    `pivot` along the unit `axis` (Rodrigues' formula, the turn counter-clockwise seen
    from the axis's tip in the coordinates as written)."""
    axis = np.asarray(axis, dtype=np.float64)
    theta = np.radians(np.asarray(degrees, dtype=np.float64))[:, None]
    arm = np.broadcast_to(np.asarray(points, dtype=np.float64) - pivot, (len(theta), 3))
    along = (arm @ axis)[:, None] * axis
    return (pivot + along + (arm - along) * np.cos(theta)
            + np.cross(axis, arm) * np.sin(theta))


def _palm_axis(facing):
    """A hand slab's thickness axis: the palm's normal, signed so that its largest
    component is positive (the clap's two hands share +z)."""
    facing = np.asarray(facing, dtype=np.float64)
    return (facing if facing[np.argmax(np.abs(facing))] > 0 else -facing) + 0.0  # no -0.0


def pose_from_wrists(wrists, hands, body=DEFAULT_BODY, head_degrees=None, head_axis=None):
    """Joints for wrist targets W (frames, 2, 3): the wrist joints, then IK for the elbows.

    `hands` (rhythm.Hand, left and right) give each palm's facing and elbow pole (the
    clap's: palms facing each other across z = 0, SPEC section 2's pole mirrored in z = 0).
    The forearm's axis ends behind the palm's middle plane, toward the back of the hand.
    `head_degrees` (frames,) turns the neck and head about the neck's base around the unit
    `head_axis` (rotate); None: they stay still.
    """
    facings = np.array([hand.facing for hand in hands], dtype=np.float64)
    poles = np.array([hand.elbow_pole for hand in hands], dtype=np.float64)
    wrist_joints = wrists + -facings * body.wrist_joint_offset
    elbows = two_bone_ik(
        body.shoulders[None], wrist_joints, body.upper_arm_length, body.forearm_length, poles[None]
    )
    palm_axes = np.stack([_palm_axis(f) for f in facings])
    neck = head = None
    if head_degrees is not None:
        base, top, back, front = neck_and_head_points(body)
        neck = np.stack([np.broadcast_to(base, (len(wrists), 3)),
                         rotate(top, base, head_axis, head_degrees)], axis=1)
        head = np.stack([rotate(back, base, head_axis, head_degrees),
                         rotate(front, base, head_axis, head_degrees)], axis=1)
    return Pose(wrists, wrist_joints, elbows, body.shoulders, palm_axes, neck, head)


@dataclass(frozen=True)
class Capsules:
    """Tapered capsules (the convex hull of two spheres) over frames: (frames, k, ...)."""

    names: tuple
    starts: np.ndarray  # (frames, k, 3)
    ends: np.ndarray  # (frames, k, 3)
    start_radii: np.ndarray  # (k,)
    end_radii: np.ndarray  # (k,)


@dataclass(frozen=True)
class Slabs:
    """Rounded boxes over frames: centre, orthonormal axes (rows), half extents, radius.

    Half extents include the corner radius: the box's surface lies at exactly +-half.
    """

    names: tuple
    centers: np.ndarray  # (frames, k, 3)
    axes: np.ndarray  # (frames, k, 3, 3): rows are the box's length, breadth, thickness axes
    half_extents: np.ndarray  # (k, 3)
    corner_radii: np.ndarray  # (k,)


@dataclass(frozen=True)
class Figure:
    """Every part of the figure as a primitive, and which parts meet at a joint."""

    capsules: Capsules
    slabs: Slabs
    joined: frozenset  # pairs of part names allowed to overlap (they share a joint)
    colours: dict = None  # the props' colours by name (the body's are the scene's)


JOINED_PARTS = frozenset(
    frozenset(pair)
    for pair in (
        ("torso", "neck"),
        ("neck", "head"),
        ("upper_arm_l", "forearm_l"),
        ("upper_arm_r", "forearm_r"),
        ("forearm_l", "hand_l"),
        ("forearm_r", "hand_r"),
    )
)


def hand_frames(pose, body=DEFAULT_BODY):
    """Hand slabs' centres and axes: each palm in its plane, pointing along the forearm.

    The slab extends from W along the forearm's direction projected onto the palm plane
    (SPEC section 2); its thickness axis is the pose's palm axis (z for the clap, so the
    palm faces stay parallel to z = 0).
    """
    forearm = pose.wrist_joints - pose.elbows
    palm_axes = CLAP_PALM_AXES if pose.palm_axes is None else pose.palm_axes
    normal = palm_axes[None]
    if np.all(np.sum(palm_axes != 0, axis=-1) == 1):  # along an axis: drop that part
        in_plane = forearm * (1.0 - np.abs(normal))
    else:
        in_plane = forearm - np.sum(forearm * normal, axis=-1, keepdims=True) * normal
    length_axis = _unit(in_plane)
    thickness_axis = np.broadcast_to(normal, length_axis.shape)
    breadth_axis = np.cross(thickness_axis, length_axis)
    centers = pose.wrists + length_axis * (body.hand_length / 2)
    axes = np.stack([length_axis, breadth_axis, thickness_axis], axis=-2)
    return centers, axes


def neck_and_head_points(body=DEFAULT_BODY):
    """The still neck's base and top and the ends of the head's capsule (back, front)."""
    neck_base, neck_top, head_center = neck_and_head(body)
    head_radius = body.head_breadth / 2
    head_back = head_center - [body.head_length / 2 - head_radius, 0.0, 0.0]
    head_front = head_center + [body.head_length / 2 - head_radius, 0.0, 0.0]
    return neck_base, neck_top, head_back, head_front


def neck_and_head(body=DEFAULT_BODY):
    """The still neck's base and top and the head's centre (the middle of its capsule)."""
    neck_base = np.array([NECK_BASE[0], body.neck_base_height + NECK_BASE[1], 0.0])
    neck_top = np.array([NECK_TOP[0], body.neck_base_height + NECK_TOP[1], 0.0])
    head_center = np.array([NECK_TOP[0], neck_top[1] + body.head_breadth / 2 + HEAD_CLEARANCE,
                            0.0])
    return neck_base, neck_top, head_center


def figure(pose, body=DEFAULT_BODY, props=()):
    """The figure's parts for every frame of `pose` (SPEC section 2), and any still
    `props` (rhythm.Prop) beside it."""
    frames = len(pose.wrists)
    shoulders = np.broadcast_to(pose.shoulders, (frames, 2, 3))
    neck, head = pose.neck_and_head_points(body)
    head_radius = body.head_breadth / 2
    capsules = Capsules(
        names=CAPSULE_NAMES,
        starts=np.concatenate([neck[:, :1], head[:, :1], shoulders, pose.elbows], axis=1),
        ends=np.concatenate([neck[:, 1:], head[:, 1:], pose.elbows, pose.wrist_joints],
                            axis=1),
        start_radii=np.array(
            [body.neck_radius, head_radius]
            + [body.upper_arm_radius] * 2
            + [body.forearm_radius_elbow] * 2
        ),
        end_radii=np.array(
            [body.neck_radius, head_radius]
            + [body.upper_arm_radius] * 2
            + [body.forearm_radius_wrist] * 2
        ),
    )
    hand_centers, hand_axes = hand_frames(pose, body)
    boxes = [(body.torso_center, body.torso_half_extents, body.torso_corner_radius)]
    boxes += [(p.center, p.half_extents, p.corner_radius) for p in props]
    still_centers = np.broadcast_to(np.array([b[0] for b in boxes]), (frames, len(boxes), 3))
    still_axes = np.broadcast_to(np.eye(3), (frames, len(boxes), 3, 3))
    hand_half = np.array([body.hand_length, body.hand_breadth, body.palm_thickness]) / 2
    slabs = Slabs(
        names=BODY_SLAB_NAMES + tuple(p.name for p in props),
        centers=np.concatenate([still_centers[:, :1], hand_centers, still_centers[:, 1:]],
                               axis=1),
        axes=np.concatenate([still_axes[:, :1], hand_axes, still_axes[:, 1:]], axis=1),
        half_extents=np.stack([np.array(boxes[0][1]), hand_half, hand_half]
                              + [np.array(b[1]) for b in boxes[1:]]),
        corner_radii=np.array(
            [body.torso_corner_radius, body.hand_corner_radius, body.hand_corner_radius]
            + [b[2] for b in boxes[1:]]
        ),
    )
    return Figure(capsules, slabs, JOINED_PARTS, {p.name: tuple(p.colour) for p in props})
