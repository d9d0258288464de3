"""GL renderer frame times and export speed (issue 3's targets), with the host's jitter.

Targets on the 2-core llvmpipe machine, anti-aliasing on: p99 <= 13.3 ms (one 75 Hz
refresh) for one 1280x1024 view and for 2x2 at 1920x1080; export of the stimulus at
1280x1024 faster than real time (> 75 frames/s).
Run: python benchmarks/bench_render.py [--frames N] [--export-seconds S]
"""

import argparse
import json
import os
import statistics
import tempfile
import time

from clapview.apps import offscreen


def null_frames(frames, length_ms):
    """p99 of `frames` busy-waits of `length_ms` each, timed like a frame: what this host
    alone adds to the p99 of work that long, with no rendering at all."""
    times = []
    for _ in range(frames):
        start = time.perf_counter()
        while time.perf_counter() - start < length_ms / 1000:
            pass
        times.append((time.perf_counter() - start) * 1000)
    return offscreen.p99(times)


def sleep_jitter(frames):
    """p99 of how late a 5 ms sleep wakes: the host's own noise floor for p99 figures."""
    late = []
    for _ in range(frames):
        start = time.perf_counter()
        time.sleep(0.005)
        late.append((time.perf_counter() - start) * 1000 - 5)
    late.sort()
    return {"sleep_late_ms_median": statistics.median(late),
            "sleep_late_ms_p99": offscreen.p99(late)}


MODES = ("analytic", "msaa", "none")  # the default, 4x MSAA, and no anti-aliasing


def export_rate(seconds, antialias):
    with tempfile.TemporaryDirectory() as folder:
        views = offscreen.stimulus_views(["ii"], "medium")
        start = time.perf_counter()
        frames = offscreen.export(views, os.path.join(folder, "b.mp4"), (1280, 1024),
                                  seconds, progress=False, antialias=antialias)
        elapsed = time.perf_counter() - start
    return {"export_1280x1024": antialias, "frames": frames,
            "frames_per_s": frames / elapsed, "realtime_factor": frames / elapsed / 75}


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--frames", type=int, default=600)
    parser.add_argument("--export-seconds", type=float, default=10.0)
    args = parser.parse_args()
    results = [sleep_jitter(args.frames)]
    for size, quad in (((1280, 1024), False), ((1920, 1080), True)):
        for antialias in MODES:
            result = offscreen.bench(size, quad, args.frames, antialias=antialias)
            result["host_floor_p99_ms"] = null_frames(args.frames, result["frame_ms_median"])
            results.append(result)
    for antialias in MODES:
        results.append(export_rate(args.export_seconds, antialias))
    for result in results:
        print(json.dumps({k: round(v, 2) if isinstance(v, float) else v
                          for k, v in result.items()}))


if __name__ == "__main__":
    main()
