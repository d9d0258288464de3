"""The full trajectory of one condition (11,235 frames at 75 Hz, IK included).

Target (issue 2): under 50 ms. Run: python benchmarks/bench_trajectory.py
"""

import statistics
import time

import numpy as np

from clapview.model import motion, schedule
from clapview.stimulus.schedules import Stimulus


def main(repeats=50):
    clap_schedule = Stimulus("ix", "large").schedule()
    frames = np.arange(schedule.frame_count(clap_schedule.duration_s, 75))
    timings = []
    for _ in range(repeats):
        start = time.perf_counter()
        motion.motion_at(clap_schedule, motion.frame_times(frames, 75))
        timings.append((time.perf_counter() - start) * 1000)
    print(f"trajectory ix/large, {len(frames)} frames: median {statistics.median(timings):.2f} ms, "
          f"max {max(timings):.2f} ms over {repeats} runs")


if __name__ == "__main__":
    main()
