"""Motions as data: the clap built in and bit-identical, the shipped wave, drum
and nod against their TOML, whole and human at every cycle of every condition, drawn at
three phases each (golden images), and `--motion` through the commands."""

import csv
import json
import math
import os
import tomllib

import numpy as np
import pytest
from helpers import run_clapview as clapview
from PIL import Image
from test_gl import GOLDEN, compare_to_golden, render

from clapview.model import body, conditions, joints, motion, rhythm, schedule
from clapview.model.noise import CLAP_COUNT
from clapview.scene import scene
from clapview.stimulus import motion_library
from clapview.stimulus.schedules import Stimulus

NEW = ("wave", "drum", "nod")


def frames_of(clap_schedule, count=None):
    total = schedule.frame_count(clap_schedule.duration_s, 75)
    frames = np.arange(total if count is None else count)
    return frames, motion.frame_times(frames, 75)


def test_clap_toml_describes_the_built_in_clap():
    parsed = motion_library.parse(tomllib.loads(motion_library.builtin_text("clap")), "file")
    assert motion_library.same_motion(parsed, rhythm.CLAP)
    assert motion_library.load("clap") is rhythm.CLAP
    # and drives the very same bytes: trajectory and every part of the figure
    for cid in ("ii", "vii", "x"):
        built_in = Stimulus(cid, "large").schedule()
        from_file = Stimulus(cid, "large", motion=parsed).schedule()
        frames, times = frames_of(built_in)
        assert (motion.trajectory_data(built_in, frames, 75)
                == motion.trajectory_data(from_file, frames, 75))
        a = body.figure(motion.motion_at(built_in, times).pose)
        b = body.figure(motion.motion_at(from_file, times).pose)
        for x, y in ((a.capsules.starts, b.capsules.starts), (a.capsules.ends, b.capsules.ends),
                     (a.slabs.centers, b.slabs.centers), (a.slabs.axes, b.slabs.axes)):
            assert np.ascontiguousarray(x).tobytes() == np.ascontiguousarray(y).tobytes()


def test_the_clap_is_the_papers_equations_bit_for_bit():
    """rhythm's general path, given the clap, is eq. 1-4 exactly (schedule.py's own form)."""
    for cid in conditions.CONDITION_IDS:
        s = Stimulus(cid, "large").schedule()
        frames, times = frames_of(s)
        moved = motion.motion_at(s, times)
        paper = schedule.wrist_targets(moved.t_in_clap, moved.periods, moved.amplitudes)
        assert paper.tobytes() == moved.pose.wrists.tobytes(), cid
        gap = schedule.hand_gap(moved.t_in_clap, moved.periods, moved.amplitudes)
        closed = gap <= schedule.PALM_HALF_THICKNESS
        onsets = motion.contact_onsets(s, times, 1 / 75)
        assert np.array_equal(onsets, closed & ~np.r_[False, closed[:-1]]), cid
        assert moved.head_degrees is None and moved.pose.neck is None


def expected_wrist(hand, t_cycle, amplitudes, cycle):
    """A wrist target straight from the TOML's numbers, by docs/motions.md's formulas, in
    plain Python (no clapview code): origin + axis * max(scale * A * w(v), hold)."""
    phase = hand.get("phase", 0.0)
    position = cycle + t_cycle - phase
    n, v = math.floor(position), position - math.floor(position)
    waveform = hand.get("waveform", "rest")
    strike = hand.get("strike", 0.25)
    if waveform == "raised_sine":
        w = (1 - math.cos(2 * math.pi * v)) / 2
    elif waveform == "sine":
        w = math.sin(2 * math.pi * v)
    elif waveform == "beat":
        w = ((1 - math.cos(math.pi * v / (1 - strike))) / 2 if v < 1 - strike
             else 1 - ((v - 1 + strike) / strike) ** 2)
    else:
        w = 0.0
    d = hand.get("scale", 0.0) * amplitudes[n % len(amplitudes)] * w
    if "hold" in hand:
        d = max(d, hand["hold"])
    axis = hand.get("axis", [0, 0, 0])
    length = math.sqrt(sum(a * a for a in axis)) or 1.0
    return [o + a / length * d for o, a in zip(hand["origin"], axis)]


@pytest.mark.parametrize("name", ("clap",) + NEW)
def test_each_waveform_follows_its_toml_at_sampled_times(name):
    described = tomllib.loads(motion_library.builtin_text(name))
    assert described["period_s"] == motion_library.load(name).mean_period_s
    for cid in ("vii", "x"):  # period and amplitude fluctuating, and neither
        s = Stimulus(cid, "large", motion=motion_library.load(name)).schedule()
        starts = schedule.clap_starts(s.periods)
        rng = np.random.default_rng(7)
        times = np.sort(rng.uniform(0, s.duration_s, 300))
        moved = motion.motion_at(s, times)
        for k, t in enumerate(times):
            cycle = int(np.searchsorted(starts, t, side="right") - 1)
            u = (t - starts[cycle]) / s.periods[cycle]
            for side, hand in enumerate(("hand_l", "hand_r")):
                want = expected_wrist(described[hand], u, s.amplitudes, cycle)
                assert np.allclose(moved.pose.wrists[k, side], want, atol=1e-12), (name, t)
            if "head" in described:
                head = described["head"]
                want = head["scale"] * s.amplitudes[cycle] * (1 - math.cos(2 * math.pi * u)) / 2
                assert abs(moved.head_degrees[k] - want) < 1e-9


def test_drum_hands_alternate_and_stay_continuous():
    drum = motion_library.load("drum")
    s = Stimulus("x", "large", motion=drum).schedule()  # every cycle alike: 0.5 s
    _, times = frames_of(s, 750)
    left = motion.motion_at(s, times).pose.wrists[:, 0]
    right_later = motion.motion_at(s, times + drum.mean_period_s / 2).pose.wrists[:, 1]
    mirror = np.array([1.0, 1.0, -1.0])
    assert np.allclose(right_later, left * mirror, atol=1e-12)  # half a cycle behind
    # every path continuous where its cycles meet, though A(n) changes there
    for cid in ("ii", "vii"):
        s = Stimulus(cid, "large", motion=drum).schedule()
        seams = schedule.clap_starts(s.periods)[1:-1]
        before = motion.motion_at(s, seams - 1e-9).pose.wrists
        after = motion.motion_at(s, seams + 1e-9).pose.wrists
        assert np.abs(after - before).max() < 1e-6, cid


def test_the_claps_joints_stay_in_their_ranges_at_the_large_magnitude():
    """(Its clearances are test_body's, at every frame.)"""
    from clapview.model import motion_check

    clap = rhythm.CLAP
    facings = np.array([hand.facing for hand in clap.hands])
    for cid in ("i", "ii", "iii", "x"):  # every amplitude sequence table 1 makes
        amplitudes = Stimulus(cid, "large").schedule().amplitudes
        pose, head = motion.pose_of(clap, motion_check.sampled_clock(clap, amplitudes))
        hand_axes = body.hand_frames(pose)[1][:, :, 0]
        angles = joints.joint_angles(pose, hand_axes, facings, head)
        assert set(angles) == {"elbow flexion", "wrist extension"}
        assert not joints.outside_limits(angles), cid
        assert 100 < angles["elbow flexion"].min() and angles["elbow flexion"].max() < 120
        assert 40 < angles["wrist extension"].min()  # extended toward the back of the hand


@pytest.mark.parametrize("name", NEW)
def test_every_motion_is_whole_and_human_at_the_large_magnitude(name):
    """No part passes through another and every joint stays in its AAOS range at 24
    phases of every cycle of every condition at c_f = 15 (conditions sharing A(n) share
    their poses: motion_check)."""
    moving = motion_library.load(name)
    found = motion_library.check(moving, "large")
    assert found.poses == 4 * CLAP_COUNT * 24  # A(n) of beta 0, 1, 2, and constant
    assert found.smallest_gap > 0.005, found
    for pair, gap in found.touching_gaps.items():
        assert gap > -1e-12, (pair, gap)  # touching, never through
    assert {frozenset(p) for p in found.touching_gaps} == set(moving.touching)
    assert not found.outside_limits and found.ok
    for joint, (low, high) in found.angle_ranges.items():
        assert joints.LIMITS_DEG[joint][0] <= low <= high <= joints.LIMITS_DEG[joint][1]
    if name == "nod":
        assert 0 == found.angle_ranges["neck flexion"][0] < found.angle_ranges[
            "neck flexion"][1] < 45


def test_the_check_finds_a_hand_through_another_and_an_elbow_past_its_range():
    clap = tomllib.loads(motion_library.builtin_text("clap"))
    clap["hand_r"]["axis"] = [0.0, 0.0, 1.0]  # the right hand follows the left through it
    crossing = motion_library.parse(clap, "crossing")
    found = motion_library.check(crossing, "small", phases=4)
    assert found.smallest_gap < 0 and not found.ok
    wrist = np.array([[[0.0, -0.5, 0.5], [0.2, -0.3, -0.45]]])  # right elbow bent shut
    pose = body.pose_from_wrists(wrist, rhythm.CLAP.hands)
    flexion = joints.elbow_flexion(pose)
    assert flexion[0, 1] > 150
    assert "elbow flexion" in joints.outside_limits({"elbow flexion": flexion})


def test_nod_turns_the_head_forward_about_the_neck_base():
    nod = motion_library.load("nod")
    s = Stimulus("x", "large", motion=nod).schedule()
    moved = motion.motion_at(s, [0.0, nod.mean_period_s / 2])
    neck, head = moved.pose.neck, moved.pose.head
    assert np.array_equal(neck[0, 0], neck[1, 0])  # the base stays
    assert abs(moved.head_degrees[1] - nod.mean_amplitude) < 1e-12  # deepest half way
    front = head[:, 1]
    assert front[1, 0] > front[0, 0] and front[1, 1] < front[0, 1]  # face forward and down
    reach = np.linalg.norm(head[:, 1] - neck[:, 0], axis=-1)
    assert abs(reach[0] - reach[1]) < 1e-12  # a turn, not a stretch
    assert np.array_equal(moved.pose.shoulders, body.DEFAULT_BODY.shoulders)


GOLDEN_PHASES = (0.0, 0.25, 0.5)  # of the motion's mean cycle, condition x (all alike)


@pytest.mark.parametrize("phase", GOLDEN_PHASES)
@pytest.mark.parametrize("name", NEW)
def test_golden_images_of_each_motion_at_three_phases(gl_context, name, phase):
    moving = motion_library.load(name)
    animation = scene.StimulusScenes(Stimulus("x", "large", motion=moving).schedule())
    image = render(gl_context, animation.at([phase * moving.mean_period_s]), (320, 256))
    golden = f"motion_{name}_{phase:g}"
    if os.environ.get("CLAPVIEW_BLESS") == "1":
        Image.fromarray(image).save(GOLDEN / f"{golden}.png")
    compare_to_golden(image, golden)


def test_motions_lists_the_built_ins_and_a_file(tmp_path):
    result = clapview("motions", "--json")
    rows = json.loads(result.stdout)["motions"]
    assert [r["name"] for r in rows] == list(motion_library.BUILT_IN)
    by_name = {r["name"]: r for r in rows}
    assert by_name["clap"]["duration_s"] == 149.8 and by_name["nod"]["moves"] == ["head"]
    assert by_name["drum"]["props"] == ["surface"]
    assert by_name["nod"]["amplitude_unit"] == "degrees"
    mine = tmp_path / "slow-clap.toml"
    mine.write_text(motion_library.builtin_text("clap").replace(
        'name = "clap"', 'name = "slow clap"').replace("period_s = 0.28", "period_s = 0.56"))
    result = clapview("motions", str(mine))
    assert result.returncode == 0, result.stderr
    assert "slow clap" in result.stdout and "299.6 s at T_avg" in result.stdout


def test_motion_reaches_trajectory_and_export(tmp_path):
    result = clapview("trajectory", "--motion", "nod", "--frames", "0:40", cwd=tmp_path)
    lines = result.stdout.splitlines()
    assert lines[0].split(",") == motion.TRAJECTORY_COLUMNS + list(motion.HEAD_COLUMNS)
    assert len(lines) == 41
    assert max(float(line.split(",")[-1]) for line in lines[1:]) > 10  # nodding, in degrees
    clap = clapview("trajectory", "--frames", "0:2", cwd=tmp_path).stdout.splitlines()[0]
    assert clap.split(",") == motion.TRAJECTORY_COLUMNS  # the clap's columns unchanged
    result = clapview("export", "--motion", "wave", "--condition", "ii", "--duration", "1",
                      "--size", "64x48", "--quiet", "--out", str(tmp_path / "w.mp4"),
                      cwd=tmp_path)
    assert result.returncode == 0 and "75 frames" in result.stdout, result.stderr


def test_a_snapshot_of_a_motion_is_its_scene(gl_context, tmp_path):
    out = tmp_path / "drum.png"
    result = clapview("snapshot", "--motion", "drum", "--condition", "ii", "--time", "0.2",
                      "--size", "160x128", "--out", str(out), cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    written = np.asarray(Image.open(out).convert("RGB"))
    drum = motion_library.load("drum")
    scenes = scene.StimulusScenes(Stimulus("ii", "medium", motion=drum).schedule()).at([0.2])
    assert len(scenes[0].slab_centres) == 4  # torso, two hands, the surface
    expected = render(gl_context, scenes, (160, 128))
    assert np.abs(written.astype(int) - expected.astype(int)).max() <= 2
    clap = render(gl_context, scene.StimulusScenes(Stimulus("ii", "medium").schedule())
                  .at([0.2]), (160, 128))
    assert (np.abs(written.astype(int) - clap.astype(int)).max(axis=2) > 30).mean() > 0.05


def test_a_protocol_shows_its_motion():
    from clapview.experiment import protocol

    base = ('name = "p"\nexperiment = 1\npresentation_s = 9\nblind = true\norder = "paper"\n'
            'magnitudes = ["large"]\nconditions = ["ii", "x"]\nrevision = false\n')
    named = protocol.parse(base + 'motion = "drum"\n')
    assert named.schedule("ii", "large").motion.name == "drum"
    table = protocol.parse(base + "[motion]\n" + motion_library.builtin_text("nod").replace(
        "[head]", "[motion.head]").replace("[hand_l]", "[motion.hand_l]").replace(
        "[hand_r]", "[motion.hand_r]"))
    assert table.motion.head is not None and table.motion.name == "nod"
    assert motion_library.same_motion(table.motion, motion_library.load("nod"))
    assert protocol.parse(base).schedule("x", "large").motion is rhythm.CLAP


def test_analysis_refuses_to_pool_sessions_of_different_motions(tmp_path):
    """Ratings of condition ii of the nod are not ratings of the clap's: one experiment's
    sessions must all have shown the same stimuli (a motion, a control) to be analysed
    together, in one database or across several."""
    import random

    from clapview.analysis import ratings
    from clapview.errors import ClapviewError
    from clapview.experiment import protocol, sheet
    from clapview.experiment.storage import Database

    base = ('experiment = 1\npresentation_s = 9\nblind = true\norder = "paper"\n'
            'magnitudes = ["medium"]\nconditions = ["ii", "x"]\nrevision = false\n')

    def database(path, sessions):
        db = Database(path)
        rng = random.Random(1)
        for participant, text in sessions:
            proto = protocol.parse(text)
            plan = protocol.plan(proto, 1)
            session = db.new_session(participant, proto, 1, plan, False)
            for trial in plan.trials:
                for item in sheet.ITEM_NUMBERS:
                    db.answer(session, trial.index, "single", item, rng.choice(sheet.SCORES))
                db.complete_sheet(session, trial.index, "single")
            db.finish_session(session)
        db.close()

    clap, nod = 'name = "claps"\n' + base, 'name = "nods"\n' + base + 'motion = "nod"\n'
    phase = 'name = "phases"\n' + base + 'control = "phase"\n'
    database(tmp_path / "clap.db", [("P1", clap), ("P2", clap)])
    database(tmp_path / "mixed.db", [("P1", clap), ("P2", nod)])
    database(tmp_path / "nod.db", [("P3", nod)])
    database(tmp_path / "phase.db", [("P4", phase)])
    assert set(ratings.read([tmp_path / "clap.db"])) == {1}
    with pytest.raises(ClapviewError, match="clap: protocol claps; nod: protocol nods"):
        ratings.read([tmp_path / "mixed.db"])
    with pytest.raises(ClapviewError, match="different stimuli"):
        ratings.read([tmp_path / "clap.db", tmp_path / "nod.db"])
    with pytest.raises(ClapviewError, match=r"control phase \(control seed 0\)"):
        ratings.read([tmp_path / "clap.db", tmp_path / "phase.db"])
    # conditions of their own control: two seeds are two different surrogates
    within = 'experiment = 1\npresentation_s = 9\nblind = true\norder = "paper"\n' \
        'magnitudes = ["medium"]\nconditions = ["ii", "ii:phase", "x"]\nrevision = false\n'
    database(tmp_path / "seeds.db", [("P5", 'name = "s1"\ncontrol_seed = 1\n' + within),
                                     ("P6", 'name = "s2"\ncontrol_seed = 2\n' + within)])
    with pytest.raises(ClapviewError, match=r"clap \(control seed 1\): protocol s1"):
        ratings.read([tmp_path / "seeds.db"])
    # the exported tables say what their sessions showed: pooling them is refused as well
    for name in ("clap", "nod", "phase"):
        done = clapview("experiment", "export", str(tmp_path / f"{name}.db"), "--out",
                        str(tmp_path / f"{name}.csv"))
        assert done.returncode == 0, done.stderr
    with open(tmp_path / "nod.csv", newline="") as stream:
        assert {row["stimulus"] for row in csv.DictReader(stream)} == {"nod"}
    assert set(ratings.read([tmp_path / "clap.csv"])) == {1}
    with pytest.raises(ClapviewError, match=r"clap: .*clap\.csv; nod: .*nod\.csv"):
        ratings.read([tmp_path / "clap.csv", tmp_path / "nod.csv"])
    with pytest.raises(ClapviewError, match=r"clap, control phase \(control seed 0\): "
                                            r"protocol phases; nod: .*nod\.csv"):
        ratings.read([tmp_path / "phase.db", tmp_path / "nod.csv"])
    # sheets typed in without the column say nothing of their stimulus: pooled unchecked
    with open(tmp_path / "nod.csv", newline="") as stream:
        typed = [{c: row[c] for c in ratings.COLUMNS} for row in csv.DictReader(stream)]
    with open(tmp_path / "typed.csv", "w", newline="") as stream:
        writer = csv.DictWriter(stream, ratings.COLUMNS)
        writer.writeheader()
        writer.writerows(typed)
    assert set(ratings.read([tmp_path / "clap.db", tmp_path / "typed.csv"])) == {1}
    before = (tmp_path / "mixed.db").read_bytes()
    result = clapview("analyze", str(tmp_path / "mixed.db"), "--out", str(tmp_path / "r"))
    assert result.returncode == 2 and len(result.stderr.splitlines()) == 1
    assert "analyze each apart" in result.stderr and not (tmp_path / "r").exists()
    assert (tmp_path / "mixed.db").read_bytes() == before


def test_a_moving_hand_takes_the_papers_raised_sine_unless_told():
    clap = tomllib.loads(motion_library.builtin_text("clap"))
    for side in ("hand_l", "hand_r"):
        del clap[side]["waveform"]
    assert motion_library.same_motion(motion_library.parse(clap, "x"), rhythm.CLAP)
    nod = motion_library.load("nod")
    assert {hand.path.waveform for hand in nod.hands} == {"rest"}  # no axis, no scale


@pytest.mark.parametrize("name", NEW)
def test_every_motion_stays_in_view_at_every_size(name):
    """Framed by the clap's camera at the sizes test_scene checks the clap at: every
    primitive's hull inside the picture, at 2,000 times of the large magnitude of a
    condition fluctuating in both T and A and of one fluctuating in A."""
    moving = motion_library.load(name)
    for cid in ("vii", "ii"):
        animation = scene.StimulusScenes(Stimulus(cid, "large", motion=moving).schedule())
        times = np.linspace(0, animation.duration_s, 2000)
        points = animation.hull_points(times).reshape(-1, 3)
        for width, height in ((1280, 1024), (960, 540), (640, 480), (512, 512)):
            pixels, depth = scene.project(animation.camera, points, width, height)
            assert pixels.min() >= 0, (name, cid, width, height)
            assert pixels[:, 0].max() <= width and pixels[:, 1].max() <= height
            assert np.all(np.abs(depth) < 1)


def test_the_docs_example_motion_is_the_shipped_drum():
    from pathlib import Path

    page = (Path(__file__).parents[1] / "docs" / "motions.md").read_text()
    section = page[page.index("## Writing a motion"):]
    start = section.index("```toml") + 7
    example = section[start:section.index("```", start)]
    written = motion_library.parse(tomllib.loads(example), "docs/motions.md")
    assert motion_library.same_motion(written, motion_library.load("drum"))
