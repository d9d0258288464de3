"""Motion export: the figure's joints as markers in NPZ, CSV and C3D, in mm in a
right-handed Z-up frame, equal to the trajectory the model gives; the C3D read back by
ezc3d with its markers, frame count and rate."""

import csv
import io
import json

import numpy as np
import pytest
from helpers import run_clapview

from clapview.export import motion_files

MM = 379.0


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    folder = tmp_path_factory.mktemp("motion")
    args = ("--condition", "ii", "--magnitude", "large", "--duration", "3")
    for fmt in ("npz", "csv", "c3d"):
        done = run_clapview("motion-export", "--format", fmt, *args, "--out",
                            str(folder / f"m.{fmt}"))
        assert done.returncode == 0, done.stderr
        assert "225 frames of 8 markers at 75 Hz" in done.stdout
    trajectory = run_clapview("trajectory", *args[:4], "--frames", "0:225")
    assert trajectory.returncode == 0, trajectory.stderr
    return folder, list(csv.DictReader(io.StringIO(trajectory.stdout)))


def test_the_markers_are_the_trajectorys_joints_in_mm_right_handed_z_up(exported):
    folder, trajectory = exported
    data = np.load(folder / "m.npz")
    points, names = data["points"], list(data["names"])
    assert points.shape == (225, 8, 3) and names == list(motion_files.MARKERS)
    assert float(data["fps"]) == 75 and str(data["units"]) == "mm"
    for side, name in (("l", "L"), ("r", "R")):
        palm = np.array([[float(r[f"w{side}_x"]), float(r[f"w{side}_z"]), float(r[f"w{side}_y"])]
                         for r in trajectory]) * MM
        elbow = np.array([[float(r[f"e{side}_x"]), float(r[f"e{side}_z"]),
                           float(r[f"e{side}_y"])] for r in trajectory]) * MM
        assert np.abs(points[:, names.index(f"{name}_PALM")] - palm).max() < 1e-9
        assert np.abs(points[:, names.index(f"{name}_ELBOW")] - elbow).max() < 1e-9
    left, right = points[0, 0], points[0, 1]  # the shoulders: a shoulder width apart, on Y
    assert left[1] == pytest.approx(MM / 2) and right[1] == pytest.approx(-MM / 2)
    assert (points[:, 2:4, 2] < 0).all()  # elbows below the shoulders: Z is up
    assert (points[:, 6:8, 0] > 0).all()  # the palms in front: X anterior
    # right-handed: X x Y = Z (anterior x left = up)
    assert np.allclose(np.cross([1, 0, 0], [0, 1, 0]), [0, 0, 1])
    rows = list(csv.DictReader(open(folder / "m.csv")))
    assert len(rows) == 225 and float(rows[10]["L_PALM_X"]) == points[10, 6, 0]


def test_the_c3d_reads_back_with_its_markers_frames_and_rate(exported):
    ezc3d = pytest.importorskip("ezc3d")
    folder, _ = exported
    points = np.load(folder / "m.npz")["points"]
    c3d = ezc3d.c3d(str(folder / "m.c3d"))
    assert c3d["parameters"]["POINT"]["LABELS"]["value"] == list(motion_files.MARKERS)
    assert c3d["parameters"]["POINT"]["RATE"]["value"][0] == 75
    assert c3d["parameters"]["POINT"]["UNITS"]["value"] == ["mm"]
    read = c3d["data"]["points"]
    assert read.shape == (4, 8, 225)
    # C3D keeps float32: within 1e-4 mm of the model's float64 positions
    assert np.abs(read[:3].transpose(2, 1, 0) - points).max() < 1e-4


def test_a_control_and_a_shoulder_width_reach_the_export(tmp_path):
    base = ("motion-export", "--format", "npz", "--condition", "ii", "--duration", "2")
    assert run_clapview(*base, "--shoulder-width-mm", "400", "--control", "phase", "--out",
                        str(tmp_path / "a.npz")).returncode == 0
    assert run_clapview(*base, "--out", str(tmp_path / "b.npz")).returncode == 0
    a, b = np.load(tmp_path / "a.npz")["points"], np.load(tmp_path / "b.npz")["points"]
    assert a[0, 0, 1] == pytest.approx(200.0) and b[0, 0, 1] == pytest.approx(MM / 2)
    assert not np.allclose(a[:, 6] / 400, b[:, 6] / MM)  # the surrogate moves the hands


def forward_kinematics(mocap, frame):
    """({joint: position}, {joint: rotation}) of a parsed BVH's frame, in its own frame."""
    from scipy.spatial.transform import Rotation

    positions, turns = {}, {}
    for name in mocap.get_joints_names():
        channels = mocap.joint_channels(name)
        values = dict(zip(channels, mocap.frame_joint_channels(frame, name, channels)))
        turn = Rotation.from_euler("ZXY", [values["Zrotation"], values["Xrotation"],
                                           values["Yrotation"]], degrees=True)
        offset = np.array(mocap.joint_offset(name), dtype=float)
        parent = mocap.joint_parent(name)
        if parent is None:
            positions[name] = offset + [values.get(f"{a}position", 0.0) for a in "XYZ"]
            turns[name] = turn
        else:
            positions[name] = positions[parent.name] + turns[parent.name].apply(offset)
            turns[name] = turns[parent.name] * turn
    return positions, turns


def end_site(mocap, positions, turns, joint):
    """Where the End Site below `joint` lies, from forward_kinematics' frame."""
    end = [c for c in mocap.get_joint(joint).children if str(c) == "End Site"][0]
    return positions[joint] + turns[joint].apply(np.array(end["OFFSET"], dtype=float))


def validated_gltf(tmp_path, *args):
    """`clapview motion-export --format gltf ARGS` through the Khronos validator (with
    Node.js): (the loaded pygltflib.GLTF2, the command's stdout)."""
    import shutil
    import subprocess
    from pathlib import Path

    import pygltflib

    node = shutil.which("node") or shutil.which("nodejs")
    if node is None:
        pytest.skip("Node.js is not installed (Debian: apt-get install nodejs)")
    out = tmp_path / "m.glb"
    done = run_clapview("motion-export", "--format", "gltf", *args, "--out", str(out))
    assert done.returncode == 0, done.stderr
    checked = subprocess.run([node, str(Path(__file__).parent / "js" / "validate_gltf.js"),
                              str(out)], capture_output=True, text=True, timeout=120)
    report = json.loads(checked.stdout)
    assert checked.returncode == 0 and report["errors"] == 0, report
    return pygltflib.GLTF2().load_binary(str(out)), done.stdout


def test_the_bvh_parsed_back_gives_the_models_joint_positions(tmp_path):
    """Forward kinematics over the parsed skeleton (the bvh package reads it): every joint
    and end site where the model puts it, within 1e-6 mm, in BVH's Y-up frame."""
    from bvh import Bvh

    out = tmp_path / "m.bvh"
    done = run_clapview("motion-export", "--format", "bvh", "--condition", "iii",
                        "--magnitude", "large", "--duration", "2", "--out", str(out))
    assert done.returncode == 0, done.stderr
    mocap = Bvh(out.read_text())
    assert mocap.nframes == 150 and mocap.frame_time == pytest.approx(1 / 75)
    assert mocap.get_joints_names() == ["Chest", "L_Shoulder", "L_Elbow", "L_Wrist",
                                        "R_Shoulder", "R_Elbow", "R_Wrist", "Neck"]
    assert run_clapview("motion-export", "--format", "npz", "--condition", "iii",
                        "--magnitude", "large", "--duration", "2", "--out",
                        str(tmp_path / "m.npz")).returncode == 0
    expected = np.load(tmp_path / "m.npz")["points"][..., [1, 2, 0]]  # Z-up -> BVH's Y-up
    names = list(motion_files.MARKERS)
    worst = 0.0
    for frame in range(0, 150, 7):
        positions, turns = forward_kinematics(mocap, frame)
        for side in "LR":
            wrist = f"{side}_Wrist"
            palm = end_site(mocap, positions, turns, wrist)
            for joint, marker in ((f"{side}_Shoulder", "SHOULDER"), (f"{side}_Elbow", "ELBOW"),
                                  (wrist, "WRIST")):
                worst = max(worst, np.abs(positions[joint] -
                                          expected[frame, names.index(f"{side}_{marker}")]).max())
            worst = max(worst, np.abs(palm - expected[frame, names.index(f"{side}_PALM")]).max())
    assert worst < 1e-6, worst


def test_the_gltf_passes_the_khronos_validator_and_its_nodes_follow_the_model(tmp_path):
    from scipy.spatial.transform import Rotation

    gltf, _ = validated_gltf(tmp_path, "--condition", "ii", "--magnitude", "large",
                             "--duration", "2")
    blob = gltf.binary_blob()

    def read(index):
        accessor = gltf.accessors[index]
        view = gltf.bufferViews[accessor.bufferView]
        width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[accessor.type]
        return np.frombuffer(blob[view.byteOffset:view.byteOffset + view.byteLength],
                             np.float32).reshape(accessor.count, width).astype(float)

    names = [n.name for n in gltf.nodes]
    (animation,) = gltf.animations
    sampled = {(names[c.target.node], c.target.path): read(animation.samplers[c.sampler].output)
               for c in animation.channels}
    times = read(animation.samplers[0].input)[:, 0]
    assert len(times) == 150 and times[-1] == pytest.approx(149 / 75)
    assert {name for name, _ in sampled} == {"upper_arm_l", "upper_arm_r", "forearm_l",
                                             "forearm_r", "hand_l", "hand_r"}
    trajectory = list(csv.DictReader(io.StringIO(run_clapview(
        "trajectory", "--condition", "ii", "--magnitude", "large", "--frames", "0:150").stdout)))
    metres = MM / 1000
    for side in "lr":
        elbow = np.array([[float(r[f"e{side}_{a}"]) for a in "zyx"] for r in trajectory])
        # the forearm's node sits on the elbow; its capsule's far end is the wrist joint
        assert np.abs(sampled[(f"forearm_{side}", "translation")] - elbow * metres).max() < 1e-6
        upper_end = sampled[(f"upper_arm_{side}", "translation")] + Rotation.from_quat(
            sampled[(f"upper_arm_{side}", "rotation")]).apply([0, 0.79 * metres, 0])
        assert np.abs(upper_end - elbow * metres).max() < 1e-6  # the upper arm ends there too


def test_a_nod_exports_its_head(tmp_path):
    """The nod's head: a HEAD marker (its centre, from the trajectory's head columns), and
    in the BVH the Neck's turn carries its end site to that centre, within 1e-6 mm."""
    from bvh import Bvh

    base = ("motion-export", "--motion", "nod", "--condition", "ii", "--magnitude", "large",
            "--duration", "1")
    assert run_clapview(*base, "--format", "npz", "--out", str(tmp_path / "n.npz")).returncode == 0
    assert run_clapview(*base, "--format", "bvh", "--out", str(tmp_path / "n.bvh")).returncode == 0
    saved = np.load(tmp_path / "n.npz")
    assert list(saved["names"]) == list(motion_files.MARKERS) + ["HEAD"]
    trajectory = list(csv.DictReader(io.StringIO(run_clapview(
        "trajectory", "--motion", "nod", "--condition", "ii", "--magnitude", "large",
        "--frames", "0:75").stdout)))
    head = np.array([[float(r[f"head_{a}"]) for a in "xzy"] for r in trajectory]) * MM
    assert np.abs(saved["points"][:, -1] - head).max() < 1e-9
    assert np.ptp(head[:, 0]) > 10  # it moves, by some mm
    mocap = Bvh((tmp_path / "n.bvh").read_text())
    for frame in (0, 20, 40, 74):
        positions, turns = forward_kinematics(mocap, frame)
        centre = end_site(mocap, positions, turns, "Neck")
        assert np.abs(centre - head[frame][[1, 2, 0]]).max() < 1e-6


def test_the_drums_gltf_carries_its_surface_and_validates(tmp_path):
    gltf, printed = validated_gltf(tmp_path, "--motion", "drum", "--duration", "1")
    assert "10 parts" in printed, printed
    names = [n.name for n in gltf.nodes]
    assert "surface" in names and gltf.animations[0].name == "drum"
    moving = {names[c.target.node] for c in gltf.animations[0].channels}
    assert "surface" not in moving and {"hand_l", "hand_r"} <= moving
