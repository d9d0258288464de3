"""The Scene and the one matrix convention, without GL."""

import numpy as np
import pytest

from clapview.model import conditions, schedule
from clapview.scene import scene
from clapview.stimulus.schedules import Stimulus

FRONT = scene.Camera(position=(5.0, 0.0, 0.0), target=(0.0, 0.0, 0.0), fov_y_deg=90.0,
                     half_width_needed=0.0)


def test_a_known_point_projects_where_the_formula_says():
    # fov 90 degrees: tan(45) = 1, so a point 1 up at depth 5 sits at NDC y = 0.2
    pixels, depth = scene.project(FRONT, np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0]]), 200, 100)
    assert pixels[1] == pytest.approx([100.0, 50.0])
    assert pixels[0] == pytest.approx([100.0, (1 - 0.2) / 2 * 100])
    assert -1 < depth[1] < 1


def test_the_figures_left_appears_on_the_viewers_right():
    pixels, _ = scene.project(FRONT, np.array([[0.0, 0.0, 0.5], [0.0, 0.0, -0.5]]), 200, 200)
    assert pixels[0, 0] > 100 > pixels[1, 0]
    pixels, _ = scene.project(scene.Camera(), np.array([[0.275, -0.686, 0.3],
                                                        [0.275, -0.686, -0.3]]), 640, 480)
    assert pixels[0, 0] > pixels[1, 0]


def test_right_handed_conversion_swaps_x_and_z():
    assert scene.to_right_handed(np.array([1.0, 2.0, 3.0])).tolist() == [3.0, 2.0, 1.0]


@pytest.fixture(scope="module")
def large_hulls():
    """Every frame's hull points at the large magnitude, by condition, with its camera:
    built once (about 112,000 frames), projected at each size."""
    hulls = {}
    for c in conditions.CONDITIONS:
        animation = scene.StimulusScenes(Stimulus(c.id, "large").schedule())
        frames = np.arange(schedule.frame_count(animation.duration_s, 75))
        hulls[c.id] = animation.camera, animation.hull_points(frames / 75).reshape(-1, 3)
    return hulls


@pytest.mark.parametrize("size", [(1280, 1024), (960, 540), (640, 480), (512, 512)])
def test_the_whole_figure_is_in_view_at_every_frame_of_the_large_magnitude(size, large_hulls):
    width, height = size
    assert len(large_hulls) == 10
    for camera, points in large_hulls.values():
        pixels, depth = scene.project(camera, points, width, height)
        assert pixels.min() >= 0 and pixels[:, 0].max() <= width and pixels[:, 1].max() <= height
        assert np.all(np.abs(depth) < 1)


def test_screen_box_holds_the_figure_and_the_crop_keeps_the_pixel_grid():
    s = scene.StimulusScenes(Stimulus("ix", "large").schedule()).at([0.1])[0]
    width, height = 640, 480
    x0, y0, x1, y1 = scene.screen_box(s, width, height)
    pixels, _ = scene.project(s.camera, s.hull_points(), width, height)
    assert x0 <= pixels[:, 0].min() and pixels[:, 0].max() <= x1
    assert y0 <= pixels[:, 1].min() and pixels[:, 1].max() <= y1
    points = scene.to_right_handed(s.hull_points())
    clip = np.c_[points, np.ones(len(points))] @ s.camera.world_to_clip(width, height) \
        @ scene.crop_matrix((x0, y0, x1, y1), width, height)
    ndc = clip[:, :2] / clip[:, 3:]
    in_box_x = (ndc[:, 0] + 1) / 2 * (x1 - x0)
    in_box_y = (1 - ndc[:, 1]) / 2 * (y1 - y0)
    assert np.allclose(in_box_x, pixels[:, 0] - x0, atol=1e-9)
    assert np.allclose(in_box_y, pixels[:, 1] - y0, atol=1e-9)


def test_scenes_carry_every_part_with_its_colour():
    s = scene.StimulusScenes(Stimulus("ii").schedule()).at([0.0, 0.1])
    assert len(s) == 2
    assert s[0].capsules.shape == (6, 8) and s[0].slab_centres.shape == (3, 3)
    assert tuple(s[0].slab_colours[1]) == scene.SKIN and tuple(s[0].slab_colours[0]) == scene.SHIRT
    assert not np.array_equal(s[0].capsules, s[1].capsules)


def test_hull_points_at_many_times_are_each_scenes_own():
    animation = scene.StimulusScenes(Stimulus("vii", "large").schedule())
    times = np.linspace(0, animation.duration_s, 97)
    together = animation.hull_points(times)
    assert together.shape[0] == len(times)
    for points, one in zip(together, animation.at(times)):
        assert points.tobytes() == one.hull_points().tobytes()
