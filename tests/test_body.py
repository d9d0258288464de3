import numpy as np
import pytest

from clapview.model import body, clearance, conditions, motion, schedule
from clapview.stimulus import series_files


def large_motions():
    for c in conditions.CONDITIONS:
        s = motion.clap_schedule(c, conditions.MAGNITUDES["large"], series_files.series_for(c.beta))
        frames = np.arange(schedule.frame_count(s.duration_s, 75))
        yield c.id, motion.motion_at(s, motion.frame_times(frames, 75))


@pytest.fixture(scope="module")
def motions():
    return dict(large_motions())


def test_ik_reaches_the_target_with_exact_bone_lengths():
    rng = np.random.default_rng(5)
    shoulder = np.array([0.0, 0.0, 0.5])
    targets = shoulder + rng.normal(size=(1000, 3)) * 0.6
    elbows = body.two_bone_ik(shoulder, targets, 0.79, 0.63, (-0.2, -1.0, 0.6))
    reach = np.linalg.norm(targets - shoulder, axis=1)
    reachable = (reach > 0.16 + 1e-6) & (reach < 1.42 - 1e-6)
    assert np.allclose(np.linalg.norm(elbows - shoulder, axis=1), 0.79, atol=1e-9)
    assert np.allclose(np.linalg.norm(targets - elbows, axis=1)[reachable], 0.63, atol=1e-9)


def test_elbow_bends_toward_the_pole():
    shoulder = np.array([[0.0, 0.0, 0.5]])
    wrist = np.array([[0.275, -0.686, 0.06]])
    elbow = body.two_bone_ik(shoulder, wrist, 0.79, 0.63, (-0.2, -1.0, 0.6))[0]
    assert elbow[1] < -0.5 and elbow[2] > 0.5  # down and outward


def test_bone_lengths_and_symmetry_in_every_frame(motions):
    b = body.DEFAULT_BODY
    for condition_id, m in motions.items():
        p = m.pose
        upper = np.linalg.norm(p.elbows - p.shoulders, axis=-1)
        lower = np.linalg.norm(p.wrist_joints - p.elbows, axis=-1)
        assert np.max(np.abs(upper - b.upper_arm_length)) < 1e-9, condition_id
        assert np.max(np.abs(lower - b.forearm_length)) < 1e-9, condition_id
        mirror = np.array([1.0, 1.0, -1.0])
        assert np.allclose(p.elbows[:, 1], p.elbows[:, 0] * mirror, atol=1e-12)
        assert np.all(p.elbows[:, 0, 2] > 0.5)  # elbows hang outward of the shoulders


def test_palms_touch_at_z_0_when_closed_and_never_interpenetrate(motions):
    for condition_id, m in motions.items():
        f = body.figure(m.pose)
        k_left, k_right = f.slabs.names.index("hand_l"), f.slabs.names.index("hand_r")
        half = f.slabs.half_extents[k_left][2]
        # the thickness axis is z exactly, so the palm face of each hand is centre -+ half
        assert np.all(f.slabs.axes[:, k_left, 2] == [0.0, 0.0, 1.0])
        left_palm = f.slabs.centers[:, k_left, 2] - half
        right_palm = f.slabs.centers[:, k_right, 2] + half
        gap = schedule.hand_gap(m.t_in_clap, m.periods, m.amplitudes)
        closed = gap <= 0.0125
        assert closed.any() and (~closed).any()
        assert np.all(np.abs(left_palm[closed]) < 1e-15)
        assert np.all(np.abs(right_palm[closed]) < 1e-15)
        assert np.all(left_palm >= -1e-15) and np.all(right_palm <= 1e-15)
        assert np.all(left_palm[~closed] > 0)


def test_no_two_parts_intersect_in_any_frame_at_the_large_magnitude(motions):
    for condition_id, m in motions.items():
        gaps = clearance.part_clearances(body.figure(m.pose))
        assert len(gaps) == 30
        for pair, gap in gaps.items():
            if pair == ("hand_l", "hand_r"):
                assert gap.min() > -1e-12, (condition_id, pair)  # they touch, palm to palm
            else:
                assert gap.min() > 0, (condition_id, pair, gap.min())


def test_clearance_functions_against_known_geometry():
    z = np.zeros((1, 3))
    x = np.array([[1.0, 0.0, 0.0]])
    up = np.array([[0.0, 1.0, 0.0]])
    # parallel unit segments 1 apart, radii 0.2 and 0.3 -> gap 0.5
    gap = clearance.capsule_capsule(z, x, (0.2, 0.2), up, up + x, (0.3, 0.3))
    assert gap == pytest.approx([0.5])
    # tapered: radius 0.4 at the near end, 0.1 far; the sphere at the origin end decides
    gap = clearance.capsule_capsule(z, x, (0.4, 0.1), up, up + x, (0.1, 0.1), pieces=64)
    assert gap[0] <= 0.5 + 1e-9 and gap[0] > 0.5 - 0.01
    # a capsule 1 above a unit box (half extents 0.5, corner 0.1): gap = 1 - 0.5 - 0.2
    gap = clearance.capsule_slab(up * 1.0, up * 1.0 + x, (0.2, 0.2), z,
                                 np.eye(3)[None], np.array([0.5, 0.5, 0.5]), 0.1)
    assert gap == pytest.approx([0.3], abs=1e-9)
    # two boxes side by side along x, 0.25 apart
    gap = clearance.slab_slab(z, np.eye(3)[None], np.full(3, 0.5), 0.1,
                              x * 1.25, np.eye(3)[None], np.full(3, 0.5), 0.1)
    assert gap == pytest.approx([0.25])
    # overlapping boxes report a negative gap
    gap = clearance.slab_slab(z, np.eye(3)[None], np.full(3, 0.5), 0.1,
                              x * 0.5, np.eye(3)[None], np.full(3, 0.5), 0.1)
    assert gap[0] < 0
