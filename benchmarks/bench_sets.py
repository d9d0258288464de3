"""Stimulus sets on Dask (issue 20): one video rendered whole against in pieces joined; POV-Ray
reference frames a second with 1 and 2 worker processes, and Dask's overhead per task
against the same tasks run in a plain loop; then,
from those figures, the wall time of the whole POV-Ray paper set (paper-povray: 30 items x
11,235 frames) on a cluster of N nodes.

Run: python benchmarks/bench_sets.py [--frames 24] [--size 1280x1024] [--nodes 100]
     [--video-seconds 20] [--video-chunk 300]"""

import argparse
import tempfile
import time
from pathlib import Path

from clapview.sets import run, spec
from clapview.sets.tasks import run_task


def reference_set(frames, size, chunk):
    return spec.parse(f'conditions = ["ii"]\nmagnitudes = ["medium"]\nsizes = ["{size}"]\n'
                      f'outputs = ["reference"]\nreference_frames = "0:{frames}"\n'
                      f'reference_chunk = {chunk}\n', "bench")


def timed_build(chosen, workers):
    with tempfile.TemporaryDirectory() as folder:
        with run.dask_client(workers) as client:
            client.submit(sum, [1]).result()  # the cluster up before the clock starts
            start = time.perf_counter()
            run.build_set(chosen, Path(folder) / "set", client=client, progress=False)
            return time.perf_counter() - start


def timed_loop(chosen):
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        for task in chosen.tasks():
            run_task(task, folder)
        return time.perf_counter() - start


def video_set(seconds, size, chunk):
    return spec.parse(f'conditions = ["ii"]\nmagnitudes = ["medium"]\nsizes = ["{size}"]\n'
                      f'outputs = ["mp4"]\nduration_s = {seconds}\n' +
                      (f"video_chunk = {chunk}\n" if chunk else ""), "bench")


def videos(seconds, size, chunk):
    """One video item on 2 workers: rendered whole (one task) against in pieces of
    `chunk` frames (the pieces on both workers, then joined without encoding again)."""
    whole = timed_build(video_set(seconds, size, None), 2)
    pieces = timed_build(video_set(seconds, size, chunk), 2)
    frames = round(seconds * 75)
    print(f"one {seconds:g} s video at {size} on 2 workers: whole {frames / whole:.0f} "
          f"frames/s ({whole:.1f} s), in pieces of {chunk} {frames / pieces:.0f} frames/s "
          f"({pieces:.1f} s)")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=24)
    parser.add_argument("--size", default="1280x1024")
    parser.add_argument("--nodes", type=int, default=100)
    parser.add_argument("--video-seconds", type=float, default=20)
    parser.add_argument("--video-chunk", type=int, default=300)
    args = parser.parse_args()
    videos(args.video_seconds, args.size, args.video_chunk)
    chosen = reference_set(args.frames, args.size, 1)
    one = timed_build(chosen, 1)
    two = timed_build(chosen, 2)
    print(f"POV-Ray {args.size}, {args.frames} frames, a task a frame: 1 worker "
          f"{args.frames / one:.2f} frames/s, 2 workers {args.frames / two:.2f} frames/s")
    # overhead: the same small tasks (64x48 frames) through Dask (one worker) and a loop
    small = reference_set(args.frames, "64x48", 1)
    loop = timed_loop(small)
    dask = timed_build(small, 1)
    overhead = (dask - loop) / args.frames
    print(f"64x48: loop {loop / args.frames * 1000:.0f} ms a task, Dask (1 worker) "
          f"{dask / args.frames * 1000:.0f} ms a task: overhead {overhead * 1000:.0f} ms a task")
    total = 30 * 11_235
    per_frame_core = one / args.frames  # POV-Ray traces with one thread a worker here
    cores = args.nodes * 2
    print(f"paper-povray: {total} frames x {per_frame_core:.2f} s = "
          f"{total * per_frame_core / 3600:.0f} CPU-hours; on {args.nodes} nodes of 2 cores "
          f"({cores} workers): {total * (per_frame_core + max(overhead, 0)) / cores / 3600:.2f}"
          " h, the manifest's hashing aside")


if __name__ == "__main__":
    main()
