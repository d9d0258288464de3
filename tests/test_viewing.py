"""Monitor profiles and visual angle: the formula, the figure sized in degrees
(projection, frames, sessions), the profiles file, `clapview monitors`."""

import csv
import json
import math
import os
import sqlite3

import numpy as np
import pytest
from helpers import run_clapview
from PIL import Image

from clapview.errors import ClapviewError
from clapview.scene import viewing
from clapview.scene.scene import BACKGROUND, SHOULDER_JOINTS, Camera, project, shoulder_pixels
from clapview.stimulus.schedules import Stimulus


def clapview(*args, env=None, cwd=None):
    return run_clapview(*args, env=env, cwd=cwd, timeout=300)


@pytest.fixture
def config(tmp_path):
    """A private $XDG_CONFIG_HOME (matplotlib's cache kept out of it)."""
    folder = tmp_path / "config"
    return folder, dict(os.environ, XDG_CONFIG_HOME=str(folder),
                        MPLCONFIGDIR=str(tmp_path / "matplotlib"))


def test_the_paper_profiles_visual_angle_is_2_atan_s_over_2d():
    paper = viewing.PAPER
    assert (paper.distance_cm, paper.resolution, paper.refresh_hz) == (150.0, (1280, 1024), 75)
    # a 20-inch diagonal of square pixels at 1280 x 1024: 20 x 2.54 x 1280 / hypot(...)
    assert paper.width_cm == pytest.approx(39.67, abs=0.005)
    for pixels in (1, 84.5, 396, 1280):
        s = pixels * paper.width_cm / 1280
        assert paper.degrees(pixels) == pytest.approx(math.degrees(2 * math.atan(s / 300)),
                                                      rel=1e-12)
        assert paper.pixels(paper.degrees(pixels)) == pytest.approx(pixels, rel=1e-12)
    assert paper.degrees(1280) == pytest.approx(15.07, abs=0.005)  # the whole screen's width
    # the textbook case: 1 cm at 57.3 cm is a degree, to within the tangent's curvature
    assert viewing.visual_angle_deg(1.0, 57.29) == pytest.approx(1.0, abs=1e-3)


@pytest.mark.parametrize("size", [(1280, 1024), (640, 480), (300, 900), (1920, 1080)])
def test_a_figure_in_degrees_spans_exactly_its_pixels_through_the_projection(size):
    sized = viewing.Viewing(viewing.PAPER, 1.4)  # fits each, the narrow one too
    camera = sized.camera()
    sized.check_fits(camera, *size)
    wanted = viewing.PAPER.pixels(1.4)
    assert camera.shoulder_px == pytest.approx(wanted)
    # the projection itself (what both renderers draw with) puts the joints that far apart
    pixels, _ = project(camera, np.array(SHOULDER_JOINTS), *size)
    assert np.linalg.norm(pixels[0] - pixels[1]) == pytest.approx(wanted, rel=1e-9)
    assert sized.figure_deg_in(camera, *size) == pytest.approx(1.4, rel=1e-9)
    # without a size asked for, the camera keeps its own field of view at every size
    plain = viewing.Viewing(viewing.PAPER)
    assert plain.camera() == Camera()
    assert plain.figure_deg_in(Camera(), *size) == pytest.approx(
        viewing.PAPER.degrees(shoulder_pixels(Camera(), *size)))
    assert viewing.Viewing().figure_deg_in(Camera(), *size) is None


def test_a_figure_too_large_for_its_view_is_refused_with_the_largest_that_fits():
    sized = viewing.Viewing(viewing.PAPER, 20.0)
    with pytest.raises(ClapviewError, match=r"does not fit a view of 1280x1024 .* at most "
                                            r"(\d+\.\d+) deg") as refused:
        sized.check_fits(sized.camera(), 1280, 1024)
    largest = float(refused.value.args[0].split("at most ")[1].split(" deg")[0])
    fits = viewing.Viewing(viewing.PAPER, largest - 0.01)
    fits.check_fits(fits.camera(), 1280, 1024)  # just under it: drawn, and whole
    over = viewing.Viewing(viewing.PAPER, largest + 0.02)
    with pytest.raises(ClapviewError, match="does not fit"):
        over.check_fits(over.camera(), 1280, 1024)
    with pytest.raises(ClapviewError, match="needs a monitor profile"):
        viewing.Viewing(None, 3.0)


def figure_width(png):
    """The rendered figure's width in pixels: columns holding anything but background."""
    rgb = np.asarray(Image.open(png).convert("RGB")).astype(int)
    background = np.round(np.array(BACKGROUND) * 255)
    columns = np.flatnonzero((np.abs(rgb - background).sum(axis=2) > 30).any(axis=0))
    return columns[-1] - columns[0] + 1


def test_snapshots_draw_the_figure_at_the_degrees_asked(tmp_path):
    widths = {}
    for degrees in (1.25, 2.5):
        out = tmp_path / f"{degrees}.png"
        result = clapview("snapshot", "--condition", "ii", "--frame", "0", "--size", "640x512",
                          "--monitor-profile", "paper", "--figure-deg", str(degrees), "--out",
                          str(out))
        assert result.returncode == 0, result.stderr
        widths[degrees] = figure_width(out)
    # the whole figure scales with the size asked: tan(1.25 deg) / tan(0.625 deg) = 2.0002
    assert widths[2.5] / widths[1.25] == pytest.approx(2.0, rel=0.02)
    # and at 2.5 deg the shoulder line is paper.pixels(2.5) = 211 px, the same share of
    # the figure's width as the default camera's shoulder line is of its figure
    share = viewing.PAPER.pixels(2.5) / widths[2.5]
    plain = shoulder_pixels(Camera(), 640, 512)
    out = tmp_path / "plain.png"
    assert clapview("snapshot", "--condition", "ii", "--frame", "0", "--size", "640x512",
                    "--out", str(out)).returncode == 0
    assert plain / figure_width(out) == pytest.approx(share, rel=0.02)


def test_profiles_are_saved_listed_and_removed_keeping_the_files_comments(config):
    folder, env = config
    path = folder / "clapview" / "monitors.toml"
    result = clapview("monitors", "save", "lab", "--width-cm", "53.1", "--distance-cm", "57",
                      "--resolution", "1920x1080", "--refresh", "120", env=env)
    assert result.returncode == 0, result.stderr
    assert path.exists() and "lab: 53.1 cm wide at 57 cm" in result.stdout
    path.write_text("# measured with a tape, 2026-12-01\n" + path.read_text())
    assert clapview("monitors", "save", "booth", "--width-cm", "40", "--distance-cm", "100",
                    "--resolution", "1280x1024", "--refresh", "75", env=env).returncode == 0
    assert path.read_text().startswith("# measured with a tape")
    listed = json.loads(clapview("monitors", "--json", env=env).stdout)
    assert [p["name"] for p in listed["profiles"]] == ["paper", "lab", "booth"]
    assert listed["profiles"][1] == {"name": "lab", "width_cm": 53.1, "distance_cm": 57.0,
                                     "resolution": [1920, 1080], "refresh_hz": 120.0,
                                     "builtin": False}
    # a saved profile sizes the figure: 36 px a degree on this one
    assert viewing.Profile("lab", 53.1, 57.0, (1920, 1080), 120.0).pixels(1) == \
        pytest.approx(36.0, abs=0.05)
    replaced = clapview("monitors", "save", "lab", "--width-cm", "52", "--distance-cm", "60",
                        "--resolution", "1920x1080", "--refresh", "120", "--replace", env=env)
    assert replaced.returncode == 0, replaced.stderr
    assert clapview("monitors", "remove", "booth", env=env).returncode == 0
    listed = json.loads(clapview("monitors", "--json", env=env).stdout)
    assert [(p["name"], p["distance_cm"]) for p in listed["profiles"]] == [
        ("paper", 150.0), ("lab", 60.0)]
    assert path.read_text().startswith("# measured with a tape")


@pytest.mark.parametrize("text, words", [
    ("[lab\n", "is not valid TOML"),
    ("[lab]\nwidth_cm = 53\n", "lacks distance_cm, resolution, refresh_hz"),
    ("[lab]\nwidth_cm = 53\ndistance_cm = 57\nresolution = [1920, 1080]\nrefresh_hz = 60\n"
     "gamma = 2.2\n", "unknown fields gamma"),
    ("[lab]\nwidth_cm = -1\ndistance_cm = 57\nresolution = [1920, 1080]\nrefresh_hz = 60\n",
     "width_cm must be a number"),
    ('[lab]\nwidth_cm = "53"\ndistance_cm = 57\nresolution = [1920, 1080]\nrefresh_hz = 60\n',
     "width_cm must be a number from 1 to 1000, got a string"),
    ('[lab]\nwidth_cm = 53\ndistance_cm = 57\nresolution = "1920x1080"\nrefresh_hz = 60\n',
     "resolution must be [width, height] in pixels, got a string"),
    ("[lab]\nwidth_cm = 50\ndistance_cm = 57\nresolution = [1920]\nrefresh_hz = 60\n",
     "resolution must be [width, height]"),
    ("[paper]\nwidth_cm = 50\ndistance_cm = 57\nresolution = [1920, 1080]\nrefresh_hz = 60\n",
     "'paper' is the built-in profile"),
    ("lab = 3\n", "must be a table"),
])
def test_a_damaged_profiles_file_is_named_and_never_rewritten(config, text, words):
    folder, env = config
    path = folder / "clapview" / "monitors.toml"
    path.parent.mkdir(parents=True)
    path.write_text(text)
    for args in (["monitors"], ["monitors", "save", "x", "--width-cm", "50", "--distance-cm",
                                "57", "--resolution", "1920x1080", "--refresh", "60"]):
        result = clapview(*args, env=env)
        assert result.returncode == 2 and len(result.stderr.splitlines()) == 1, result.stderr
        assert words in result.stderr and str(path) in result.stderr
    assert path.read_text() == text


def test_monitors_lists_the_connected_ones_and_their_modes(virtual_display, config):
    _, env = config
    result = clapview("monitors", "--json", env=dict(env, DISPLAY=virtual_display))
    assert result.returncode == 0, result.stderr
    monitors = json.loads(result.stdout)["monitors"]
    assert len(monitors) == 1 and monitors[0]["mode"][:2] == [1280, 1024]  # helpers' Xvfb
    text = clapview("monitors", env=dict(env, DISPLAY=virtual_display)).stdout
    assert "connected monitors:\n  0: " in text and "now 1280x1024" in text
    without = {k: v for k, v in env.items() if k != "DISPLAY"}
    text = clapview("monitors", env=without)
    assert text.returncode == 0 and "connected monitors: unknown (no display" in text.stdout


def test_a_session_records_the_figures_visual_angle_per_presentation(virtual_display, tmp_path,
                                                                    config):
    _, env = config
    env = dict(env, DISPLAY=virtual_display)
    proto = tmp_path / "sized.toml"
    proto.write_text('name = "sized"\nexperiment = 1\npresentation_s = 1\nblind = true\n'
                     'order = "random"\nmagnitudes = ["medium"]\nconditions = ["ii", "x"]\n'
                     'revision = false\nmonitor = "paper"\nfigure_deg = 2.5\n'
                     'photodiode = "top-right"\n')
    db = tmp_path / "sized.db"
    result = clapview("experiment", "run", str(proto), "--participant", "p", "--data", str(db),
                      "--simulate", "2", "--speed", "2", "--lang", "en", "--size", "640x512",
                      env=env)
    assert result.returncode == 0, result.stderr
    assert "shoulder width is 2.50 deg on monitor paper" in result.stderr
    with sqlite3.connect(db) as connection:
        angles = connection.execute("SELECT figure_deg FROM presentations").fetchall()
        options = json.loads(connection.execute("SELECT options FROM runs").fetchone()[0])
        logs = [row[0] for row in connection.execute("SELECT frame_log FROM presentations")]
    assert angles == [(2.5,), (2.5,)]
    assert options["monitor_profile"]["name"] == "paper" and options["figure_deg"] == 2.5
    assert options["photodiode"] == {"corner": "top-right", "size_px": 40, "mode": "contact",
                                     "layout": "views"}
    # the protocol's patch is drawn in every presentation and logged per frame
    from helpers import logged_contact_onsets

    
    for log in logs:
        rows = list(csv.DictReader(open(log)))
        lit = logged_contact_onsets(Stimulus(rows[0]["condition"], "medium").schedule(),
                                    rows, 1 / 75)
        assert [r["photodiode"] for r in rows] == ["1" if on else "0" for on in lit]
        assert lit.sum() >= 1
    # the export's presentations table carries it
    out = tmp_path / "r.csv"
    assert clapview("experiment", "export", str(db), "--out", str(out),
                    "--include-simulated", env=env).returncode == 0
    shown = list(csv.DictReader(open(tmp_path / "r-presentations.csv")))
    assert [row["figure_deg"] for row in shown] == ["2.5", "2.5"]
