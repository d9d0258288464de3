"""The live player in a real glfw window on a private Xvfb display, driven by real X input.

This VM's host stalls every process now and then (a bare sleep-then-spin pacing loop
misses refreshes here too: 11 stalls in 6 s once), so these tests pin exact bookkeeping
and the skip-not-slow rule, and bound the late frames (half) far below what a player too
slow for 75 Hz would show (nearly all); BENCHMARKS.md records the measured counts.
"""

import csv
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import SMALL_WINDOW, logged_contact_onsets
from helpers import run_clapview as clapview

from clapview.apps import window as window_module
from clapview.errors import ClapviewError
from clapview.stimulus.schedules import Stimulus

IFI = 1 / 75


def start(spawn, display, log, *args):
    env = dict(os.environ, DISPLAY=display)
    return spawn([sys.executable, "-m", "clapview", "play", "--size", SMALL_WINDOW,
                             "--frame-log", str(log), *args], env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def frames_of(log):
    with open(log, newline="") as stream:
        return list(csv.DictReader(stream))


def events_of(log):
    with open(Path(log).with_name(Path(log).stem + ".events.csv"), newline="") as stream:
        return list(csv.DictReader(stream))


def wait_for_frames(log, count, timeout=30):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if Path(log).exists() and len(frames_of(log)) >= count:
            return
        time.sleep(0.05)
    raise AssertionError(f"the player logged fewer than {count} frames")


def window_id(display, player):
    if not shutil.which("xdotool"):
        pytest.skip("xdotool is not installed (Debian: apt-get install xdotool)")
    env = dict(os.environ, DISPLAY=display)
    found = subprocess.run(["xdotool", "search", "--pid", str(player.pid), "--name",
                            "^clapview"], env=env, capture_output=True, text=True).stdout.split()
    assert found, "no clapview window on the display"
    return found[0], env


def press(display, player, *keys):
    wid, env = window_id(display, player)
    subprocess.run(["xdotool", "windowfocus", "--sync", wid], env=env, check=True)
    for key in keys:
        subprocess.run(["xdotool", "key", key], env=env, check=True)
        time.sleep(0.3)


def check_log(rows, first_key_frame=None):
    """Every frame logged once, refreshes strictly increasing, gaps = missed + 1, and each
    frame's pose the one of its refresh's time (a late frame skips, never slows)."""
    assert [int(r["frame"]) for r in rows] == list(range(len(rows)))
    refreshes = [int(r["refresh"]) for r in rows]
    missed = [int(r["missed"]) for r in rows]
    for previous, current, lost in zip(refreshes, refreshes[1:], missed[1:]):
        assert current - previous - 1 == lost
    # before any key: stimulus time t was planned for refresh t / IFI + origin
    # the loop's clock starts at refresh 1 (FrameLoop), known, not read off frame 0, whose
    # own flip may be late on a busy machine (seen: frame 0 at refresh 2, which shifted
    # every later frame's plan by one and made on-time frames look early)
    origin = 1
    for row in rows[:first_key_frame]:
        planned = round(float(row["stimulus_time"]) / IFI) + origin
        assert planned <= int(row["refresh"])  # never shown before its time
        if row["missed"] == "0":
            assert int(row["refresh"]) - planned <= 1  # on time: its own refresh's pose
    return sum(missed)


def test_a_presentation_logs_every_frame_on_the_75_hz_grid(virtual_display, tmp_path, spawn):
    log = tmp_path / "frames.csv"
    player = start(spawn, virtual_display, log, "--duration", "3")
    out, err = player.communicate(timeout=60)
    assert player.returncode == 0, err
    assert "self-pacing at 75 Hz" in err and "frames " in out and "missed refreshes" in out
    rows = frames_of(log)
    missed = check_log(rows)
    assert int(rows[-1]["refresh"]) - int(rows[0]["refresh"]) + 1 == pytest.approx(225, abs=2)
    # the flips keep the 75 Hz clock's rate: over the whole presentation, time per refresh
    # (a median of single intervals drifts when a busy host delays some flips within their
    # refresh: 13.125 ms seen under four test workers on two cores)
    span = float(rows[-1]["flip_time"]) - float(rows[0]["flip_time"])
    assert span / (int(rows[-1]["refresh"]) - int(rows[0]["refresh"])) == pytest.approx(
        IFI, rel=0.005)
    # a player too slow for 75 Hz is late on nearly every frame; a host stall makes one
    # frame late by several refreshes (seen here: 3 late frames, 26 refreshes, in 3 s; and
    # 32 late frames of 193 with the suite and a second suite on the two cores at once), so
    # the bound sits at half the frames: under it on any host, far over it when too slow
    late = sum(1 for r in rows if r["missed"] != "0")
    assert late <= max(3, 0.5 * len(rows)), f"{late} late frames of {len(rows)} ({missed} missed)"
    assert {r["pacing"] for r in rows} == {"self"}
    # PsychoPy's drop rule, row by row: an interval over 1.2 x the frame's (the first frame's
    # from the grid's origin, a flip at time 0); the log keeps microseconds, so an interval
    # within 2 us of the threshold is the player's own call (seen once: 0 against 1)
    flips = [0.0] + [float(r["flip_time"]) for r in rows]
    for row, a, b in zip(rows, flips, flips[1:]):
        if abs(b - a - 1.2 * IFI) > 2e-6:
            assert int(row["dropped"]) == int(b - a > 1.2 * IFI), (row, b - a)
    assert f"dropped frames {sum(int(r['dropped']) for r in rows)} " in out
    assert all(float(r["draw_ms"]) > 0 for r in rows)  # each frame's drawing time, logged


def test_keys_switch_on_a_following_frame_and_are_logged(virtual_display, tmp_path, spawn):
    log = tmp_path / "frames.csv"
    player = start(spawn, virtual_display, log, "--duration", "20")
    wait_for_frames(log, 20)
    press(virtual_display, player, "3", "Right", "Up", "q", "space", "space", "r", "h", "Escape")
    out, err = player.communicate(timeout=30)
    assert player.returncode == 0, err
    events = events_of(log)
    actions = [e["action"] for e in events]
    assert actions == ["condition iii", "condition iv", "magnitude large", "quad on",
                       "pause", "resume", "restart", "hud on", "quit"]
    rows = frames_of(log)
    switch = int(events[0]["effective_frame"])
    check_log(rows, first_key_frame=switch)
    by_frame = {int(r["frame"]): r for r in rows}
    assert by_frame[switch - 1]["condition"] == "ii" and by_frame[switch]["condition"] == "iii"
    quad = int(events[3]["effective_frame"])
    assert by_frame[quad]["condition"] == "i,ii,iii,x" and by_frame[quad]["magnitude"] == "large"
    paused = [r for r in rows if r["paused"] == "1"]
    assert paused and len({r["stimulus_time"] for r in paused}) == 1
    restart = int(events[6]["effective_frame"])
    assert float(by_frame[restart]["stimulus_time"]) < 0.05
    assert int(rows[-1]["frame"]) == int(events[-1]["effective_frame"]) - 1  # Esc: last frame


def test_closing_the_window_ends_the_presentation_with_a_complete_log(virtual_display, tmp_path,
                                                                    spawn):
    Xlib_display = pytest.importorskip("Xlib.display", reason="python-xlib (test extra)")
    from Xlib import X
    from Xlib.protocol import event

    log = tmp_path / "frames.csv"
    player = start(spawn, virtual_display, log, "--duration", "20")
    wait_for_frames(log, 20)
    wid, _ = window_id(virtual_display, player)
    display = Xlib_display.Display(virtual_display)
    window = display.create_resource_object("window", int(wid))
    protocols = display.intern_atom("WM_PROTOCOLS")
    delete = display.intern_atom("WM_DELETE_WINDOW")
    window.send_event(event.ClientMessage(window=window, client_type=protocols,
                                          data=(32, [delete, X.CurrentTime, 0, 0, 0])))
    display.flush()
    out, err = player.communicate(timeout=30)
    display.close()
    assert player.returncode == 0, err
    rows = frames_of(log)
    check_log(rows)
    assert events_of(log) == []  # it was the window, not a key
    assert f"frames {len(rows)}," in out


def test_quad_from_the_start_and_blind_titles(virtual_display, tmp_path, spawn):
    log = tmp_path / "frames.csv"
    player = start(spawn, virtual_display, log, "--duration", "20", "--quad", "x,iii,ii,i", "--blind")
    wait_for_frames(log, 10)
    wid, env = window_id(virtual_display, player)
    title = subprocess.run(["xdotool", "getwindowname", wid], env=env, capture_output=True,
                           text=True).stdout.strip()
    assert title == "clapview"  # blind: no label anywhere
    press(virtual_display, player, "h", "Escape")
    player.communicate(timeout=30)
    assert frames_of(log)[0]["condition"] == "x,iii,ii,i"
    assert [e["action"] for e in events_of(log)] == ["hud refused (blind)", "quit"]




def test_no_display_names_the_ways_forward(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    result = clapview("play", "--frame-log", str(tmp_path / "f.csv"), env=env)
    assert result.returncode == 2 and result.stderr.count("\n") == 1
    assert "clapview export" in result.stderr and "xvfb-run" in result.stderr


@pytest.mark.parametrize("args, words", [
    (["--monitor", "3"], "monitor 3 does not exist"),
    (["--condition", "xi"], "unknown condition"),
    (["--quad", "i,ii"], "four"),
    (["--refresh", "0"], "--refresh"),
    (["--duration", "-1"], "--duration"),
])
def test_bad_input_is_one_line_and_nothing_is_presented(virtual_display, tmp_path, args, words):
    log = tmp_path / "f.csv"
    result = clapview("play", "--frame-log", str(log), *args,
                      env=dict(os.environ, DISPLAY=virtual_display))
    assert result.returncode == 2 and words in result.stderr, result.stderr
    assert result.stderr.count("\n") == 1
    assert not log.exists() and not log.with_name("f.events.csv").exists()  # no file at all


def test_default_frame_log_names_never_collide(tmp_path, monkeypatch):
    """Two presentations started in the same second each get a log of their own (the
    second is not refused for a name the first took), and a log never opened by a frame
    leaves no file."""
    from clapview.apps.presentation import FrameLog

    monkeypatch.chdir(tmp_path)
    first, second = FrameLog(), FrameLog()
    assert first.path != second.path and first.events_path != second.events_path
    assert {p.name for p in tmp_path.iterdir()} == {
        first.path.name, first.events_path.name, second.path.name, second.events_path.name}
    first.frame(0, 1, 0.0, "ii", "medium", 0, 0.0, False, "self", 1.0)
    first.close()
    second.discard()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [first.path.name, first.events_path.name])
    numbered = FrameLog(first.path, events=False, numbered=True)
    assert numbered.path.name == first.path.stem + "-2.csv"
    numbered.close()
    with pytest.raises(ClapviewError, match="never overwritten"):
        FrameLog(first.path)


def test_an_unwritable_or_existing_frame_log_is_refused(virtual_display, tmp_path):
    env = dict(os.environ, DISPLAY=virtual_display)
    result = clapview("play", "--frame-log", "/nonexistent/dir/f.csv", env=env)
    assert result.returncode == 2 and "cannot write there" in result.stderr
    existing = tmp_path / "old.csv"
    existing.write_text("yesterday's log\n")
    result = clapview("play", "--frame-log", str(existing), env=env)
    assert result.returncode == 2 and "never overwritten" in result.stderr
    assert existing.read_text() == "yesterday's log\n"


class Mode:
    """A stand-in for glfw's vidmode tuple."""

    def __init__(self, width, height, rate):
        self.size = type("Size", (), {"width": width, "height": height})()
        self.refresh_rate = rate


def test_a_window_is_the_default_cut_to_its_screen_or_a_size_the_screen_holds():
    from clapview.apps.window import fitted_size

    assert fitted_size(None, (800, 600)) == (800, 600)
    assert fitted_size(None, (1920, 1080)) == (1280, 1024)
    assert fitted_size(None, (1920, 1000)) == (1280, 1000)  # a panel's height less
    assert fitted_size((1000, 800), (1920, 1080)) == (1000, 800)
    assert fitted_size((800, 600), (800, 600)) == (800, 600)
    with pytest.raises(ClapviewError, match="--size 1280x1024 does not fit monitor 1's "
                                            "screen, which holds a window of 800x600"):
        fitted_size((1280, 1024), (800, 600), 1)


def test_mode_choice_for_a_requested_refresh():
    at60, at75, at75_small = Mode(1920, 1080, 60), Mode(1920, 1080, 75), Mode(1280, 1024, 75)
    modes = [at60, at75, at75_small]
    assert window_module.choose_mode(at75, modes, 75, False, False) is at75
    assert window_module.choose_mode(at60, modes, 75, True, False) is at75  # largest at 75
    with pytest.raises(ClapviewError, match="a window cannot"):
        window_module.choose_mode(at60, modes, 75, False, False)
    with pytest.raises(ClapviewError, match="cannot refresh at 85 Hz .*60 Hz, 75 Hz"):
        window_module.choose_mode(at60, modes, 85, True, False)
    assert window_module.choose_mode(at60, modes, 85, True, True) is at60  # forced
    unknown = Mode(1280, 1024, 0)  # Xvfb reports no rate: judged by measured flips
    assert window_module.choose_mode(unknown, [unknown], 75, True, False) is unknown


def test_the_players_photodiode_patch_is_logged_on_contact_frames(virtual_display, tmp_path,
                                                                  spawn):
    
    log = tmp_path / "pd.csv"
    player = start(spawn, virtual_display, log, "--duration", "2", "--photodiode", "top-right")
    _, err = player.communicate(timeout=60)
    assert player.returncode == 0, err
    rows = frames_of(log)
    expected = logged_contact_onsets(Stimulus("ii", "medium").schedule(), rows, IFI)
    assert [r["photodiode"] for r in rows] == ["1" if on else "0" for on in expected]
    # 2 s of claps at ~0.28 s: about seven contacts, each lit on its first frame shown
    # (where the player skipped its frame, the next); one is enough to make the comparison
    # above mean something, and a stall longer than a contact leaves that one unlit
    assert expected.sum() >= 1
    # and without the option the column is empty
    plain = tmp_path / "plain.csv"
    assert start(spawn, virtual_display, plain, "--duration", "0.3").wait(timeout=60) == 0
    assert {r["photodiode"] for r in frames_of(plain)} == {""}


def test_a_control_surrogate_plays_and_is_named_in_the_summary(virtual_display, tmp_path,
                                                                spawn):
    player = start(spawn, virtual_display, tmp_path / "frames.csv", "--duration", "0.5",
                   "--control", "shuffle", "--control-seed", "4")
    out, err = player.communicate(timeout=60)
    assert player.returncode == 0, err
    assert "control shuffle (seed 4, not on x)" in out


def test_a_motion_plays_named_and_lights_the_photodiode_at_each_cycle(virtual_display,
                                                                      tmp_path, spawn):
    """The drum has no hold: the patch lights on the first frame of each cycle (a left
    strike), as contact_onsets says, and the summary names the motion."""
    from clapview.stimulus import motion_library

    log = tmp_path / "drum.csv"
    player = start(spawn, virtual_display, log, "--duration", "2", "--motion", "drum",
                   "--photodiode", "top-right")
    out, err = player.communicate(timeout=60)
    assert player.returncode == 0, err
    assert "motion drum" in out
    rows = frames_of(log)
    drum = Stimulus("ii", "medium", motion=motion_library.load("drum")).schedule()
    expected = logged_contact_onsets(drum, rows, IFI)
    assert [r["photodiode"] for r in rows] == ["1" if on else "0" for on in expected]
    assert 3 <= expected.sum() <= 5  # 2 s of 0.5 s cycles


@pytest.mark.parametrize("lines", [["condition ii medium", "time 12.3 s", "missed refreshes 46"],
                                   ["WWWWWWWWWWWWWWWWWWWW", "i"]])
def test_the_huds_text_has_as_much_room_right_as_left(lines):
    from clapview.apps.player import hud_image

    image = hud_image(lines)
    ink = np.argwhere(image[..., :3].min(axis=2) > 128)  # the white glyphs' pixels
    height, width = image.shape[:2]
    left, right = ink[:, 1].min(), width - 1 - ink[:, 1].max()
    top, bottom = ink[:, 0].min(), height - 1 - ink[:, 0].max()
    assert left >= 10 and abs(left - right) <= 2, (left, right)
    assert top >= 10 and bottom >= 10, (top, bottom)
