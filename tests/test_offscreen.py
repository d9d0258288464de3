"""Snapshots, export and bench through the command line, headless."""

import csv
import io
import json
import os
import re
import subprocess
import time

import imageio_ffmpeg
import numpy as np
import pytest
from helpers import run_clapview as clapview

from clapview.scene import viewing
from clapview.stimulus.schedules import Stimulus
from PIL import Image


@pytest.fixture(autouse=True)
def _needs_gl(gl_context):
    """Every test here renders: skipped (with the reason) where no GL context exists."""


def test_snapshot_writes_a_png_of_the_size_asked(tmp_path):
    out = tmp_path / "a.png"
    result = clapview("snapshot", "--condition", "ii", "--frame", "30", "--size", "320x256",
                      "--out", str(out))
    assert result.returncode == 0, result.stderr
    image = Image.open(out)
    assert image.size == (320, 256)
    pixels = np.asarray(image.convert("RGB"))
    assert len(np.unique(pixels.reshape(-1, 3), axis=0)) > 50  # a figure, not a blank


def test_snapshot_by_frame_equals_snapshot_by_time(tmp_path):
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    assert clapview("snapshot", "--condition", "v", "--frame", "75", "--size", "160x128",
                    "--out", str(a)).returncode == 0
    assert clapview("snapshot", "--condition", "v", "--time", "1.0", "--size", "160x128",
                    "--out", str(b)).returncode == 0
    assert np.array_equal(np.asarray(Image.open(a)), np.asarray(Image.open(b)))


def test_quad_snapshot(tmp_path):
    out = tmp_path / "q.png"
    result = clapview("snapshot", "--quad", "i,ii,iii,x", "--time", "2", "--size", "320x180",
                      "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert Image.open(out).size == (320, 180)


def test_exported_clip_has_75_frames_a_second_exactly(tmp_path):
    out, frames = tmp_path / "clip.mp4", tmp_path / "frames"
    result = clapview("export", "--condition", "ii", "--duration", "2", "--size", "160x128",
                      "--png-dir", str(frames), "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert "150 frames" in result.stdout
    assert imageio_ffmpeg.count_frames_and_secs(str(out)) == (150, 2.0)
    reader = imageio_ffmpeg.read_frames(str(out))
    meta = next(reader)
    assert meta["fps"] == 75 and meta["size"] == (160, 128)
    reader.close()
    pngs = sorted(frames.glob("frame_*.png"))
    assert len(pngs) == 150 and pngs[-1].name == "frame_000149.png"
    assert not list(tmp_path.glob(".clip.mp4*"))  # no temporary left behind


def test_export_prints_its_own_speed(tmp_path):
    out = tmp_path / "clip.mp4"
    result = clapview("export", "--condition", "ii", "--duration", "1", "--size", "64x48",
                      "--quiet", "--out", str(out))
    assert result.returncode == 0, result.stderr
    last = result.stdout.strip().splitlines()[-1]
    found = re.fullmatch(rf"{re.escape(str(out))}: 75 frames at 75 fps: (\d+\.\d) s of video "
                         r"in (\d+\.(\d+)) s, (\d+\.\d\d)x real time", last)
    assert found, last
    video_s, elapsed_s, ratio = (float(found[k]) for k in (1, 2, 4))
    assert imageio_ffmpeg.count_frames_and_secs(str(out)) == (75, video_s)
    # the ratio is the video's length over the elapsed time, each as printed (rounded)
    half = 0.5 * 10.0 ** -len(found[3])
    low = video_s / (elapsed_s + half) - 0.005
    high = video_s / max(elapsed_s - half, 1e-9) + 0.005
    assert elapsed_s > 0 and low <= ratio <= high, (video_s, elapsed_s, ratio)


def test_quad_export(tmp_path):
    out = tmp_path / "quad.mp4"
    result = clapview("export", "--quad", "i,ii,iii,x", "--duration", "0.4", "--size",
                      "192x108", "--quiet", "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert imageio_ffmpeg.count_frames_and_secs(str(out))[0] == 30


def test_bench_json_has_the_contract_fields():
    result = clapview("bench", "--size", "160x128", "--frames", "5", "--json")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert {"renderer", "size", "quad", "frames", "frame_ms_median", "frame_ms_p99"} <= set(report)
    assert report["frames"] == 5 and report["size"] == "160x128" and report["quad"] is False
    assert 0 < report["frame_ms_median"] <= report["frame_ms_p99"]
    assert report["cpu_ms_median"] > 0


@pytest.mark.parametrize("args, words", [
    (["snapshot", "--condition", "xi", "--frame", "1"], "unknown condition"),
    (["snapshot", "--condition", "ii", "--frame", "-1"], "--frame"),
    (["snapshot", "--condition", "ii", "--time", "-0.5"], "--time"),
    (["snapshot", "--condition", "ii", "--frame", "1", "--size", "12x"], "WIDTHxHEIGHT"),
    (["snapshot", "--condition", "ii", "--frame", "1", "--size", "0x10"], "positive"),
    (["snapshot", "--condition", "ii", "--frame", "1", "--size", "99999x100"], "limit"),
    (["snapshot", "--quad", "i,ii,iii", "--frame", "1"], "four"),
    (["snapshot", "--frame", "1"], "--condition"),
    (["export", "--condition", "ii", "--size", "161x128"], "even"),
    (["export", "--condition", "ii", "--duration", "-2"], "--duration"),
    (["bench", "--frames", "0"], "--frames"),
    (["bench", "--antialias", "ssaa"], "invalid choice"),
    (["bench", "--antialias", "msaa", "--samples", "-1"], "--samples"),
    (["snapshot", "--condition", "ii", "--frame", "1", "--antialias", "4x"], "--antialias"),
])
def test_bad_input_is_one_line_exit_2(tmp_path, args, words):
    result = clapview(*args, "--out", str(tmp_path / "x.png")) if args[0] != "bench" \
        else clapview(*args)
    assert result.returncode == 2, result.stderr
    assert result.stderr.count("\n") == 1 and words in result.stderr, result.stderr
    assert not (tmp_path / "x.png").exists()


def test_unwritable_outputs_change_nothing(tmp_path):
    result = clapview("snapshot", "--condition", "ii", "--frame", "1",
                      "--out", "/nonexistent/dir/a.png")
    assert result.returncode == 2 and "cannot write" in result.stderr
    keep = tmp_path / "keep.mp4"
    keep.write_bytes(b"precious")
    result = clapview("export", "--condition", "ii", "--duration", "1", "--size", "161x128",
                      "--out", str(keep))
    assert result.returncode == 2 and keep.read_bytes() == b"precious"
    result = clapview("export", "--condition", "ii", "--duration", "0.2",
                      "--out", "/nonexistent/dir/a.mp4")
    assert result.returncode == 2 and "cannot write" in result.stderr


def test_no_gl_context_is_one_clear_line(tmp_path):
    env = dict(os.environ, __EGL_VENDOR_LIBRARY_FILENAMES="/nonexistent/egl.json")
    env.pop("DISPLAY", None)
    result = clapview("snapshot", "--condition", "ii", "--frame", "1", "--gl-backend", "egl",
                      "--out", str(tmp_path / "a.png"), env=env)
    assert result.returncode == 2
    assert "no OpenGL 3.3 context" in result.stderr and result.stderr.count("\n") == 1
    assert "egl: " in result.stderr and not (tmp_path / "a.png").exists()


def test_exported_frames_are_the_renderers_the_right_way_up(tmp_path):
    out, snapshot = tmp_path / "clip.mp4", tmp_path / "frame.png"
    assert clapview("export", "--condition", "ix", "--duration", "0.2", "--size", "320x256",
                    "--quiet", "--out", str(out)).returncode == 0
    assert clapview("snapshot", "--condition", "ix", "--frame", "10", "--size", "320x256",
                    "--out", str(snapshot)).returncode == 0
    reader = imageio_ffmpeg.read_frames(str(out))
    next(reader)
    decoded = [np.frombuffer(frame, np.uint8).reshape(256, 320, 3) for frame in reader]
    expected = np.asarray(Image.open(snapshot).convert("RGB")).astype(int)
    # H.264 at CRF 18 changes levels a little; upside down or another frame, a lot
    assert np.abs(decoded[10].astype(int) - expected).mean() < 2
    assert np.abs(decoded[10][::-1].astype(int) - expected).mean() > 5
    assert np.abs(decoded[0].astype(int) - expected).mean() > 0.5


def test_an_encoder_that_stops_fails_the_export_cleanly(tmp_path, monkeypatch):
    from clapview.errors import ClapviewError
    from clapview.export import offscreen

    def failing_writer(*args, **kwargs):
        yield
        for _ in range(3):
            yield
        raise OSError("[Errno 32] Broken pipe\n\nFFMPEG COMMAND: ...")

    monkeypatch.setattr(imageio_ffmpeg, "write_frames", failing_writer)
    out = tmp_path / "clip.mp4"
    out.write_bytes(b"an earlier export")
    animations = [Stimulus("ii").animation()]
    with pytest.raises(ClapviewError, match=r"encoder \(ffmpeg\) stopped: \[Errno 32\] Broken pipe$"):
        offscreen.export(animations, out, (64, 48), 1.0, progress=False)
    assert out.read_bytes() == b"an earlier export"  # untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clip.mp4"]  # no temporary left


def recording_writer(received):
    """An encoder stand-in (imageio-ffmpeg's generator protocol) keeping what it is sent."""
    while True:
        frame = yield
        if frame is not None:
            received.append(frame)


def test_the_encoder_feeder_sends_every_frame_in_order():
    from clapview.export.offscreen import _Feeder

    received = []
    feeder = _Feeder(recording_writer(received))
    for k in range(50):
        feeder.put(k)
    feeder.finish()
    assert received == list(range(50))


@pytest.mark.parametrize("ending", ["finish", "abandon"])
def test_the_encoder_feeder_survives_a_lost_wake_up(ending):
    """A signal raised inside the queue's notify (between releasing the waiting thread's
    lock and taking it off the list) leaves a stale waiter that takes the next wake-up:
    an export interrupted there once hung for good. The feeder must still end."""
    import threading

    from clapview.export.offscreen import _Feeder

    received = []
    feeder = _Feeder(recording_writer(received))
    feeder.put(0)
    deadline = time.monotonic() + 30
    while received != [0]:  # the thread has taken frame 0 and waits for the next
        assert time.monotonic() < deadline
        time.sleep(0.01)
    stale = threading.Lock()
    stale.acquire()
    with feeder.frames.mutex:  # as an interrupted notify leaves it: first in line
        feeder.frames.not_empty._waiters.appendleft(stale)
    ender = threading.Thread(target=feeder.finish if ending == "finish" else feeder.abandon)
    ender.start()
    ender.join(timeout=30)
    assert not ender.is_alive(), f"{ending} hung after a lost wake-up"
    assert received == [0] and not feeder.thread.is_alive()


def test_the_first_middle_and_last_frames_decode_to_their_snapshots(tmp_path):
    """Frame-exact export: video frame k is the snapshot of stimulus frame k, within what
    H.264 at CRF 18 changes (PSNR >= 40 dB), for the first, a middle and the last frame."""
    out = tmp_path / "clip.mp4"
    assert clapview("export", "--condition", "ii", "--duration", "1", "--size", "320x256",
                    "--quiet", "--out", str(out)).returncode == 0
    reader = imageio_ffmpeg.read_frames(str(out))
    next(reader)
    decoded = [np.frombuffer(frame, np.uint8).reshape(256, 320, 3).astype(float)
               for frame in reader]
    assert len(decoded) == 75
    for k in (0, 37, 74):
        snapshot = tmp_path / f"frame{k}.png"
        assert clapview("snapshot", "--condition", "ii", "--frame", str(k), "--size",
                        "320x256", "--out", str(snapshot)).returncode == 0
        expected = np.asarray(Image.open(snapshot).convert("RGB")).astype(float)
        psnr = {j: 10 * np.log10(255**2 / np.mean((decoded[j] - expected) ** 2))
                for j in {k, max(k - 1, 0), min(k + 1, 74)}}
        assert psnr[k] >= 40, (k, psnr)
        assert psnr[k] == max(psnr.values()), (k, psnr)  # its own frame, not a neighbour


def top_level_boxes(path):
    """The MP4's top-level box types in file order (ISO BMFF: 32-bit size, 4-byte type)."""
    import struct

    boxes, data = [], path.read_bytes()
    at = 0
    while at + 8 <= len(data):
        size, kind = struct.unpack(">I4s", data[at:at + 8])
        if size == 1:
            size = struct.unpack(">Q", data[at + 8:at + 16])[0]
        boxes.append(kind.decode("ascii", "replace"))
        at += size if size else len(data)
    return boxes


def test_an_mp4_is_faststart_and_vp9_goes_in_webm(tmp_path):
    mp4, webm = tmp_path / "clip.mp4", tmp_path / "clip.webm"
    for out, extra in ((mp4, ["--crf", "23", "--preset", "veryfast"]), (webm, ["--codec", "vp9"])):
        result = clapview("export", "--condition", "ii", "--duration", "0.4", "--size",
                          "160x128", "--quiet", *extra, "--out", str(out))
        assert result.returncode == 0, result.stderr
        assert imageio_ffmpeg.count_frames_and_secs(str(out))[0] == 30
    boxes = top_level_boxes(mp4)
    assert "moov" in boxes and boxes.index("moov") < boxes.index("mdat")  # index first
    assert webm.read_bytes()[:4] == b"\x1a\x45\xdf\xa3"  # EBML: Matroska/WebM
    probe = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(webm)],
                           capture_output=True, text=True)
    assert "Video: vp9" in probe.stderr and "75 fps" in probe.stderr


def contact_onset_frames(condition, frames):
    """The first frame of each palm contact, from `trajectory` (W_L's z rests at 0.0125)."""
    result = clapview("trajectory", "--condition", condition, "--frames", f"0:{frames}")
    rows = list(csv.DictReader(io.StringIO(result.stdout)))
    together = [abs(float(r["wl_z"]) - 0.0125) < 1e-12 for r in rows]
    return [k for k in range(frames) if together[k] and (k == 0 or not together[k - 1])]


def patch_levels(out, size, corner_box):
    reader = imageio_ffmpeg.read_frames(str(out))
    next(reader)
    x0, y0, x1, y1 = corner_box
    return [np.frombuffer(f, np.uint8).reshape(size[1], size[0], 3)[y0:y1, x0:x1].mean()
            for f in reader]


def test_a_contact_whose_frame_a_live_player_skipped_lights_the_next_frame_shown():
    """Patch.lit: frames one refresh apart are lit on a contact's first frame; where the
    frame before was skipped, the first frame shown after the contact began is; a paused
    stimulus (no time since the frame before) lights nothing."""
    from types import SimpleNamespace

    from clapview.model.motion import contact_onsets
    from clapview.scene.photodiode import Patch

    ifi = 1 / 75
    animation = SimpleNamespace(clap_schedule=Stimulus("ii", "medium").schedule())
    frames = np.arange(300) * ifi
    onsets = np.flatnonzero(contact_onsets(animation.clap_schedule, frames, ifi))
    assert len(onsets) >= 5 and onsets[0] == 0
    patch = Patch("top-left")

    def lit(k, since=None):
        return patch.lit([animation], frames[k], ifi, k, since)[0]

    for k in onsets[1:]:
        assert lit(k) and lit(k, ifi) and not lit(k + 1) and not lit(k - 1)
        assert lit(k + 1, 2 * ifi)  # the contact's first frame skipped: the next one shown
        assert lit(k + 2, 4 * ifi)  # and after a longer stall
        assert not lit(k + 2, ifi)  # shown one refresh after a frame that showed it
        assert not lit(k, 0.0)  # paused on it: lit once, not every frame of the pause
        assert lit(k, -frames[k])  # a restart: the frame's own rule
    assert lit(0) and not lit(0, 0.0)


def test_the_photodiode_patch_lights_exactly_on_contact_frames(tmp_path):
    out = tmp_path / "pd.mp4"
    assert clapview("export", "--condition", "ii", "--duration", "1", "--size", "160x128",
                    "--photodiode", "top-left", "--quiet", "--out", str(out)).returncode == 0
    levels = patch_levels(out, (160, 128), (4, 4, 36, 36))  # inside the 40 px square
    onsets = contact_onset_frames("ii", 75)
    assert onsets[0] == 0 and len(onsets) >= 3
    assert [k for k, level in enumerate(levels) if level > 128] == onsets
    assert all(level < 40 or level > 215 for level in levels)  # black or white, nothing else
    # 2x2: one patch per quadrant, each lit by its own condition's contacts
    quad = tmp_path / "quad.mp4"
    assert clapview("export", "--quad", "i,ii,iii,x", "--duration", "1", "--size", "320x256",
                    "--photodiode", "bottom-right", "--quiet", "--out", str(quad)).returncode == 0
    for (x, y), condition in zip(((160, 128), (320, 128), (160, 256), (320, 256)),
                                 ("i", "ii", "iii", "x")):
        levels = patch_levels(quad, (320, 256), (x - 36, y - 36, x - 4, y - 4))
        assert [k for k, level in enumerate(levels) if level > 128] == \
            contact_onset_frames(condition, 75), condition


def test_the_patch_alternates_every_frame_and_one_patch_can_serve_the_2x2(tmp_path):
    out = tmp_path / "alternate.mp4"
    assert clapview("export", "--condition", "ii", "--duration", "0.5", "--size", "160x128",
                    "--photodiode", "top-right", "--photodiode-mode", "alternate",
                    "--photodiode-size", "20", "--quiet", "--out", str(out)).returncode == 0
    levels = patch_levels(out, (160, 128), (142, 2, 158, 18))  # inside the 20 px square
    assert [level > 128 for level in levels] == [k % 2 == 0 for k in range(len(levels))]
    beside = patch_levels(out, (160, 128), (112, 2, 136, 18))  # where a 40 px one would be
    assert all(40 < level < 215 for level in beside)
    # one patch for the 2x2 frame: white where any quadrant's contact begins, and the
    # quadrants' own corners left to the figure's background
    quad = tmp_path / "frame.mp4"
    assert clapview("export", "--quad", "i,ii,iii,x", "--duration", "1", "--size", "320x256",
                    "--photodiode", "bottom-left", "--photodiode-layout", "frame",
                    "--quiet", "--out", str(quad)).returncode == 0
    levels = patch_levels(quad, (320, 256), (4, 220, 36, 252))
    onsets = set().union(*(contact_onset_frames(c, 75) for c in ("i", "ii", "iii", "x")))
    assert {k for k, level in enumerate(levels) if level > 128} == onsets
    quadrant_corner = patch_levels(quad, (320, 256), (164, 220, 196, 252))
    assert all(40 < level < 215 for level in quadrant_corner)  # no patch there
    # snapshots light it on exactly the frames the video does
    onset = contact_onset_frames("ii", 75)[1]
    for frame, level in ((onset, 255), (onset + 1, 0), (onset - 1, 0)):
        still = tmp_path / f"still{frame}.png"
        assert clapview("snapshot", "--condition", "ii", "--frame", str(frame), "--size",
                        "160x128", "--photodiode", "bottom-right", "--out",
                        str(still)).returncode == 0
        rgb = np.asarray(Image.open(still).convert("RGB"))
        assert (rgb[-40:, -40:] == level).all() and (rgb[-41, -41] != level).any(), frame
    # in degrees on a profile: 1 deg on the paper's monitor is 84.5 px
    big = tmp_path / "deg.png"
    assert clapview("snapshot", "--condition", "ii", "--frame", "0", "--size", "320x256",
                    "--monitor-profile", "paper", "--photodiode", "top-left",
                    "--photodiode-size", "1deg", "--out", str(big)).returncode == 0
    rgb = np.asarray(Image.open(big).convert("RGB"))
    white = np.flatnonzero((rgb[0] == 255).all(axis=1))
    assert len(white) == round(viewing.PAPER.pixels(1.0)) == 84
