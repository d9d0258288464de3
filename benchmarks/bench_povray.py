"""POV-Ray seconds per frame against the GL renderer's milliseconds per frame (issue 5):
same frames, same sizes, same machine, same run.
Run: python benchmarks/bench_povray.py [--frames 3]
"""

import argparse
import json
import os
import statistics
import time

from clapview.export import offscreen
from clapview.render import povray
from clapview.stimulus.schedules import Stimulus


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--frames", type=int, default=3)
    args = parser.parse_args()
    animations = [Stimulus("ix", "large").animation()]
    times = [k * 0.37 for k in range(args.frames)]
    scenes = [offscreen.scenes_at(animations, t)[0] for t in times]
    for size in ((640, 480), (1280, 1024)):
        traced = []
        for s in scenes:
            start = time.perf_counter()
            povray.render_png(s, *size, threads=os.cpu_count())
            traced.append(time.perf_counter() - start)
        renderer = offscreen.open_renderer(size)
        drawn = []
        for _ in range(20):
            for s in scenes:
                start = time.perf_counter()
                renderer.render([s])
                renderer.ctx.finish()
                drawn.append((time.perf_counter() - start) * 1000)
        pov_s, gl_ms = statistics.median(traced), statistics.median(drawn)
        print(json.dumps({"size": f"{size[0]}x{size[1]}", "povray_s_per_frame": round(pov_s, 3),
                          "povray_threads": os.cpu_count(), "povray_antialias": "+A0.3 +AM2 +R3",
                          "gl_ms_per_frame": round(gl_ms, 2), "gl_msaa": renderer.samples,
                          "ratio": round(pov_s * 1000 / gl_ms)}))


if __name__ == "__main__":
    main()
