"""The online edition's JavaScript model (clapview/web/static/model.js) against the Python
one, run by Node.js: every condition and magnitude, and the wave, drum and nod at three
conditions, wrists, elbows, hands and every part at 2,000 sampled times, and the camera's
matrices and projection (issues 18, 19)."""

import base64
import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from clapview import motion_library
from clapview.model import body, motion
from clapview.web import build
from clapview.model.conditions import CONDITION_IDS, MAGNITUDES
from clapview.scene import Camera, project
from clapview.model.rhythm import CLAP
from clapview.stimulus.schedules import Stimulus

STATIC = Path(__file__).parents[1] / "clapview" / "web" / "static"
CHECK = Path(__file__).parent / "js" / "model_check.js"


def as_float64(array):
    """An array for model_check.js: its shape and its float64 bytes (base64), exact and
    quicker to write and read than the same numbers as JSON text."""
    return {"shape": list(array.shape),
            "float64": base64.b64encode(np.ascontiguousarray(array, "<f8").tobytes()).decode()}


def test_the_javascript_model_equals_the_python_one(tmp_path):
    node = shutil.which("node") or shutil.which("nodejs")
    if node is None:
        pytest.skip("Node.js is not installed (Debian: apt-get install nodejs)")
    rng = np.random.default_rng(18)
    schedules = []
    chosen = [(c, m, None) for c in CONDITION_IDS for m in MAGNITUDES]
    chosen += [(c, "large", name) for name in ("wave", "drum", "nod") for c in ("ii", "vii", "x")]
    for condition, magnitude, name in chosen:
        moving = motion_data = None
        if name is not None:
            moving = motion_library.load(name)
            motion_data = build.motion_data(moving)
        s = Stimulus(condition, magnitude, motion=moving or CLAP).schedule()
        # 2,000 times over two loops of the stimulus, the first clap's start among them
        times = np.sort(np.concatenate([[0.0, s.duration_s, 1 / 75],
                                        rng.uniform(0, 2 * s.duration_s, 1997)]))
        moved = motion.motion_at(s, times)
        centres, axes = body.hand_frames(moved.pose)
        parts = body.figure(moved.pose, props=s.motion.props)
        schedules.append({
            "motion": motion_data,
            "capsules": np.concatenate([parts.capsules.starts, parts.capsules.ends], axis=2),
            "slab_centres": parts.slabs.centers,
            "periods": s.periods.tolist(), "amplitudes": s.amplitudes.tolist(),
            "times": times, "claps": moved.claps.astype(float), "wrists": moved.pose.wrists,
            "elbows": moved.pose.elbows, "wrist_joints": moved.pose.wrist_joints,
            "hands": np.concatenate([centres[:, :, None, :], axes], axis=2),
            "onsets": motion.contact_onsets(s, times, 1 / 75).astype(float)})
    views = []
    points = [[0.0, 0.0, 0.5], [0.0, 0.0, -0.5], [0.275, -0.686, 0.2], [-0.14, 0.6, 0.0]]
    for width, height in ((1280, 1024), (640, 512), (300, 900), (1920, 1080)):
        camera = Camera()
        pixels, _ = project(camera, np.array(points), width, height)
        views.append({"width": width, "height": height, "points": points,
                      "pixels": pixels.tolist(),
                      "to_clip": camera.world_to_clip(width, height).tolist(),
                      "to_camera": camera.world_to_camera().tolist()})
    cases = tmp_path / "cases.json"
    cases.write_text(json.dumps({"schedules": schedules, "views": views}, default=as_float64))
    done = subprocess.run([node, str(CHECK), str(STATIC), str(cases)], capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    worst = json.loads(done.stdout)
    print("largest differences, JavaScript against Python:", worst)
    assert worst["claps"] == 0 and worst["onsets"] == 0, worst
    for quantity in ("wrists", "elbows", "wrist_joints", "hands", "capsules", "slab_centres",
                     "matrices"):
        assert worst[quantity] <= 1e-9, (quantity, worst)
    assert worst["pixels"] <= 1e-6, worst  # a millionth of a pixel
