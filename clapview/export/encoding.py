"""The video encoder's settings: codecs, their containers and quality, x264's presets,
checked before any frame is drawn (the command line takes its choices from here)."""

import os
from pathlib import Path

from clapview.errors import ClapviewError

# x264's fastest preset: at CRF 18 the quality is the same and the file about four times
# larger than "veryfast", but on two cores encoding then leaves room to draw in real time
ENCODER_PRESET = "ultrafast"
# x264 gets the cores the rasterizer does not need: ffmpeg's own choice (1.5 threads a core)
# left the two cores of the test machine oversubscribed; one thread there exported 126
# frames/s against 110 (benchmarks/bench_export.py, BENCHMARKS.md). Measured on 2 cores only.
ENCODER_THREADS = max(1, (os.cpu_count() or 1) - 1)
# --codec: the encoder, the containers it goes in (the first the default), its default CRF
CODECS = {"h264": ("libx264", (".mp4", ".mov", ".mkv"), 18),
          "vp9": ("libvpx-vp9", (".webm", ".mkv"), 24)}  # WebM for browsers
X264_PRESETS = ("ultrafast", "superfast", "veryfast", "faster", "fast", "medium", "slow",
                "slower", "veryslow")
MAX_CRF = {"h264": 51, "vp9": 63}


def check_video_size(size):
    if size[0] % 2 or size[1] % 2:
        raise ClapviewError(f"a video (yuv420p) needs an even width and height, got "
                            f"{size[0]}x{size[1]}")


def encoder_settings(out, codec="h264", crf=None, preset=None):
    """(ffmpeg's encoder, its output options, the suffix of the temporary file) for `out`,
    checked against the codec. H.264 MP4s are written faststart (the index at
    the front, so a browser starts playing before the whole file is loaded); VP9 at
    constant quality (-b:v 0), libvpx's fastest realtime speed."""
    encoder, containers, default_crf = CODECS[codec]
    suffix = Path(out).suffix.lower()
    if suffix not in containers:
        raise ClapviewError(f"--out {out}: a {codec} video goes in a "
                            f"{' or '.join(containers)} file")
    crf = default_crf if crf is None else crf
    if not 0 <= crf <= MAX_CRF[codec]:
        raise ClapviewError(f"--crf for {codec} is 0-{MAX_CRF[codec]}, got {crf}")
    if codec == "h264":
        params = ["-preset", preset or ENCODER_PRESET, "-crf", str(crf)]
        if suffix in (".mp4", ".mov"):
            params += ["-movflags", "+faststart"]
    else:
        if preset is not None:
            raise ClapviewError("--preset is x264's (--codec h264)")
        params = ["-crf", str(crf), "-b:v", "0", "-deadline", "realtime", "-cpu-used", "8",
                  "-row-mt", "1"]
    return encoder, ["-vf", "vflip", *params, "-threads", str(ENCODER_THREADS)], suffix
