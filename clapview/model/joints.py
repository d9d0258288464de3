"""The figure's joint angles, and the human ranges they must stay within.

The ranges are the American Academy of Orthopaedic Surgeons' normal active ranges (AAOS,
Joint Motion: Method of Measuring and Recording, 1965), as tabulated in Norkin & White,
Measurement of Joint Motion: A Guide to Goniometry (F. A. Davis), appendix A: elbow
flexion 0-150 degrees with no extension past straight (0: no hyperextension); wrist
flexion 0-80 and extension 0-70; cervical flexion 0-45 and extension 0-45. Vectorised over
frames; degrees throughout.
"""

import numpy as np

# name -> (lowest, highest) degrees; a negative angle is the opposite movement
LIMITS_DEG = {
    "elbow flexion": (0.0, 150.0),  # AAOS: flexion 0-150, extension 0
    "wrist extension": (-80.0, 70.0),  # AAOS: extension 0-70; flexion (negative) 0-80
    "neck flexion": (-45.0, 45.0),  # AAOS: cervical flexion 0-45; extension 0-45
}
LIMITS_SOURCE = ("AAOS (1965) via Norkin & White, Measurement of Joint Motion, appendix A")


def _unit(vectors):
    return vectors / np.linalg.norm(vectors, axis=-1, keepdims=True)


def _angle(a, b):
    """Angles in degrees between vectors a and b (..., 3), by atan2 (exact near 0 and 180)."""
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1),
                                 np.sum(a * b, axis=-1)))


def elbow_flexion(pose):
    """(frames, 2): 180 minus the angle at the elbow between the upper arm and forearm
    (0: straight)."""
    return 180.0 - _angle(pose.shoulders[None] - pose.elbows, pose.wrist_joints - pose.elbows)


def wrist_extension(pose, hand_axes, facings):
    """(frames, 2): the hand's bend from the forearm's line, positive toward the back of
    the hand (extension, dorsiflexion), negative toward the palm (flexion). `hand_axes`:
    the hand slabs' length axes (frames, 2, 3); `facings` (2, 3) the palms' normals."""
    forearm = _unit(pose.wrist_joints - pose.elbows)
    bend = _angle(forearm, hand_axes)
    toward_palm = np.sum(forearm * np.asarray(facings)[None], axis=-1)
    return np.where(toward_palm > 0, bend, -bend)


def joint_angles(pose, hand_axes, facings, head_degrees=None):
    """{name: angles} for every joint LIMITS_DEG names (the neck's only where it turns)."""
    angles = {"elbow flexion": elbow_flexion(pose),
              "wrist extension": wrist_extension(pose, hand_axes, facings)}
    if head_degrees is not None:
        angles["neck flexion"] = np.asarray(head_degrees)
    return angles


def outside_limits(angles):
    """The joints whose angles leave their range: {name: (lowest, highest) seen}."""
    found = {}
    for name, values in angles.items():
        low, high = LIMITS_DEG[name]
        seen = (float(np.min(values)), float(np.max(values)))
        if seen[0] < low - 1e-9 or seen[1] > high + 1e-9:
            found[name] = seen
    return found
