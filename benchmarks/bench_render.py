"""GL renderer frame times and export speed (issue 3's targets), with the host's jitter.

Targets on the 2-core llvmpipe machine, anti-aliasing on: p99 <= 13.3 ms (one 75 Hz
refresh) for one 1280x1024 view and for 2x2 at 1920x1080; export of the stimulus at
1280x1024 faster than real time (> 75 frames/s).
Run: python benchmarks/bench_render.py [--frames N] [--export-seconds S]
Its first lines are the host's own noise: how late a 5 ms sleep wakes, and how long the same
8 ms of work (calibrated on one CPU just before) takes on every CPU at once.
"""

import argparse
import json
import os
import statistics
import tempfile
import time

from clapview.export import offscreen
from clapview.stimulus.schedules import Stimulus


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


def _timed_work(args):
    """Durations (ms) of `chunks` runs of the same pure-Python work, `size` steps each."""
    size, chunks = args
    times = []
    for _ in range(chunks):
        start = time.perf_counter()
        total = 0
        for i in range(size):
            total += i * i
        times.append((time.perf_counter() - start) * 1000)
    return times


def host_work_spread(frames, length_ms=8.0, cpus=None):
    """The same fixed work timed on every CPU at once: its median and p99 show how far
    this host's own speed moves under a full load, for work that takes `length_ms` (one
    process a CPU, as a frame keeps every CPU busy). A p99 well over the median here puts
    the renderer's p99 on the host, not on the frame."""
    import concurrent.futures

    probe = 200_000
    steps = int(probe * length_ms / min(_timed_work((probe, 5))))
    cpus = cpus or os.cpu_count() or 1
    with concurrent.futures.ProcessPoolExecutor(cpus) as pool:
        times = sorted(t for part in pool.map(_timed_work, [(steps, frames)] * cpus)
                       for t in part)
    return {"host_work_ms_median": statistics.median(times),
            "host_work_ms_p99": offscreen.p99(times)}


def sleep_jitter(frames):
    """p99 of how late a 5 ms sleep wakes: the host's own noise floor for p99 figures."""
    late = []
    for _ in range(frames):
        start = time.perf_counter()
        time.sleep(0.005)
        late.append((time.perf_counter() - start) * 1000 - 5)
    return {"sleep_late_ms_median": statistics.median(late),
            "sleep_late_ms_p99": offscreen.p99(late)}


MODES = ("analytic", "msaa", "none")  # the default, 4x MSAA, and no anti-aliasing


def export_rate(seconds, antialias):
    with tempfile.TemporaryDirectory() as folder:
        animations = [Stimulus("ii", "medium").animation()]
        start = time.perf_counter()
        frames = offscreen.export(animations, os.path.join(folder, "b.mp4"), (1280, 1024),
                                  seconds, progress=False, antialias=antialias)
        elapsed = time.perf_counter() - start
    return {"export_1280x1024": antialias, "frames": frames,
            "frames_per_s": frames / elapsed, "realtime_factor": frames / elapsed / 75}


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--frames", type=int, default=600)
    parser.add_argument("--export-seconds", type=float, default=10.0)
    args = parser.parse_args()
    results = [sleep_jitter(args.frames), host_work_spread(args.frames)]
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
