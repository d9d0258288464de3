"""Export speed (issue 21): frames a second and the ratio to real time, with the CPU time the
renderer's process and ffmpeg each spent a frame, for export configurations run alternately
in fresh processes (rasterizer threads, x264 threads), so a busy host spreads over all of
them alike; and where one frame's time goes, stage by stage.

Run: python benchmarks/bench_export.py [--seconds S] [--runs N] [--size WxH] [--quad]
(--seconds 149.8: the whole stimulus, as README's main job)."""

import argparse
import json
import os
import subprocess
import sys
import time

# (name, LP_NUM_THREADS, x264 threads: "auto" for ffmpeg's choice, None for clapview's;
# incremental: only what moved drawn anew each frame, as GLRenderer.render can)
CONFIGURATIONS = {
    "before: every frame drawn whole (clapview's threads)": (None, None, False),
    "now: clapview's defaults (incremental)": (None, None, True),
    "incremental, rasterizer 1, x264 1": ("1", "1", True),
    "incremental, rasterizer 2, x264 auto": ("2", "auto", True),
}

CHILD = r"""
import json, os, resource, sys, time
seconds, width, height, quad, threads, incremental = json.loads(sys.argv[1])
import imageio_ffmpeg
original = imageio_ffmpeg.write_frames
def with_threads(*args, **kwargs):
    if threads is not None:  # replace clapview's -threads (the last one wins in ffmpeg,
        # but "auto" is ffmpeg's default: drop clapview's instead)
        params = list(kwargs["output_params"])
        if "-threads" in params:
            at = params.index("-threads")
            del params[at:at + 2]
        kwargs["output_params"] = params + ([] if threads == "auto" else ["-threads", threads])
    return original(*args, **kwargs)
imageio_ffmpeg.write_frames = with_threads
from clapview.export import offscreen
from clapview.stimulus import schedules
offscreen.INCREMENTAL = incremental
ids = ["i", "ii", "iii", "x"] if quad else ["ii"]
animations = schedules.animations([schedules.Stimulus(c) for c in ids])
peak_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
start = time.perf_counter()
frames = offscreen.export(animations, sys.argv[2], (width, height),
                          seconds, progress=False)
wall = time.perf_counter() - start
me = resource.getrusage(resource.RUSAGE_SELF)
ffmpeg = resource.getrusage(resource.RUSAGE_CHILDREN)
print(json.dumps({"frames": frames, "wall": wall,
                  "cpu_ms": (me.ru_utime + me.ru_stime) * 1000 / frames,
                  "ffmpeg_cpu_ms": (ffmpeg.ru_utime + ffmpeg.ru_stime) * 1000 / frames,
                  "rss_growth_mb": (me.ru_maxrss - peak_before) / 1024}))
"""

STAGES = r"""
import json, sys, time
import numpy as np
from clapview import defaults
from clapview.export import offscreen
from clapview.stimulus import schedules
width, height, quad = json.loads(sys.argv[1])
ids = ["i", "ii", "iii", "x"] if quad else ["ii"]
animations = schedules.animations([schedules.Stimulus(c) for c in ids])
renderer = offscreen.open_renderer((width, height), defaults.SAMPLES, defaults.ANTIALIAS, None)
n = 300
def timed(step):
    for k in range(20):
        step(k)
    wall, cpu = time.perf_counter(), time.process_time()
    for k in range(n):
        step(k)
    return ((time.perf_counter() - wall) * 1000 / n, (time.process_time() - cpu) * 1000 / n)
out = {}
out["scenes (model)"] = timed(lambda k: offscreen.scenes_at(animations, k / 75))
def draw(k):
    renderer.render(offscreen.scenes_at(animations, k / 75))
    renderer.ctx.finish()
out["+ draw and rasterize"] = timed(draw)
def read(k):
    renderer.render(offscreen.scenes_at(animations, k / 75))
    renderer.read_bottom_up(components=4)
out["+ read back RGBA"] = timed(read)
def drawn_anew(k):
    renderer.render(offscreen.scenes_at(animations, k / 75), incremental=True)
    renderer.ctx.finish()
out["draw and rasterize, only what moved"] = timed(drawn_anew)
print(json.dumps(out))
"""


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--size", default="1280x1024")
    parser.add_argument("--quad", action="store_true")
    args = parser.parse_args()
    width, height = map(int, args.size.split("x"))
    out = "/tmp/clapview-bench-export.mp4"
    results = {name: [] for name in CONFIGURATIONS}
    for run in range(args.runs):
        for name, (lp, threads, incremental) in CONFIGURATIONS.items():
            env = {k: v for k, v in os.environ.items() if k != "LP_NUM_THREADS"}
            if lp is not None:
                env["LP_NUM_THREADS"] = lp
            done = subprocess.run([sys.executable, "-c", CHILD,
                                   json.dumps([args.seconds, width, height, args.quad, threads,
                                               incremental]),
                                   out], env=env, capture_output=True, text=True, check=True)
            results[name].append(json.loads(done.stdout))
    print(f"export of {args.seconds:g} s at {width}x{height}{' 2x2' if args.quad else ''}, "
          f"{args.runs} runs, alternating ({time.strftime('%Y-%m-%d %H:%M')})")
    print("| configuration | frames/s (each run) | x real time (median) | process CPU ms/frame | "
          "ffmpeg CPU ms/frame | RSS growth MB |")
    print("|---|---|---|---|---|---|")
    for name, runs in results.items():
        rates = sorted(r["frames"] / r["wall"] for r in runs)
        median = rates[len(rates) // 2]
        print(f"| {name} | {', '.join(f'{r:.1f}' for r in rates)} | {median / 75:.2f} | "
              f"{sum(r['cpu_ms'] for r in runs) / len(runs):.2f} | "
              f"{sum(r['ffmpeg_cpu_ms'] for r in runs) / len(runs):.2f} | "
              f"{max(r['rss_growth_mb'] for r in runs):.1f} |")
    os.remove(out)
    stages = subprocess.run([sys.executable, "-c", STAGES,
                             json.dumps([width, height, args.quad])],
                            env=dict(os.environ, LP_NUM_THREADS="2"), capture_output=True,
                            text=True, check=True)
    print("\nOne frame, stage by stage (serial, 2 rasterizer threads; ms wall, ms CPU):")
    for stage, (wall, cpu) in json.loads(stages.stdout).items():
        print(f"- {stage}: {wall:.2f} wall, {cpu:.2f} CPU")


if __name__ == "__main__":
    main()
