"""A 90 s live presentation under Xvfb, single view and 2x2 at 1280x1024 (issue 4).

Targets: 0 missed refreshes, flip-interval SD under 0.5 ms, resident memory flat (growth
under 5 MB), and under 1.5 s from the command to the first presented frame.
Run: python benchmarks/bench_player.py [--seconds 90]   (starts its own Xvfb)
"""

import argparse
import csv
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def rss_mb(pid):
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return None


def present(display, seconds, quad, samples, folder):
    log = Path(folder) / f"frames-{'quad' if quad else 'single'}-{samples}.csv"
    args = [sys.executable, "-m", "clapview", "play", "--size", "1280x1024",
            "--duration", str(seconds), "--frame-log", str(log), "--samples", str(samples)]
    if quad:
        args += ["--quad", "i,ii,iii,x"]
    launched = time.monotonic()
    player = subprocess.Popen(args, env=dict(os.environ, DISPLAY=display),
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first_frame, memory = None, []
    while player.poll() is None:
        if first_frame is None and log.exists() and log.stat().st_size > 100:
            first_frame = time.monotonic() - launched
        size = rss_mb(player.pid) if player.poll() is None else None
        if size:
            memory.append((time.monotonic() - launched, size))
        time.sleep(0.25)
    out, err = player.communicate()
    with open(log, newline="") as stream:
        rows = list(csv.DictReader(stream))
    flips = [float(r["flip_time"]) for r in rows]
    intervals = [(b - a) * 1000 for a, b in zip(flips, flips[1:])]
    missed = [int(r["missed"]) for r in rows]
    settled = [m for t, m in memory if t > 5]  # after start-up and the first allocations
    return {
        "mode": "2x2" if quad else "single", "samples": samples, "size": "1280x1024",
        "seconds": seconds,
        "frames": len(rows), "missed_refreshes": sum(missed),
        "late_frames": sum(1 for m in missed if m),
        "interval_ms_mean": statistics.fmean(intervals),
        "interval_ms_sd": statistics.pstdev(intervals),
        "interval_ms_sd_on_time_frames": statistics.pstdev(
            [i for i, m in zip(intervals, missed[1:]) if m == 0] or [0.0]),
        "interval_ms_max": max(intervals),
        "rss_mb_start": settled[0] if settled else None,
        "rss_mb_end": settled[-1] if settled else None,
        "rss_growth_mb": (settled[-1] - settled[0]) if settled else None,
        "seconds_to_first_stimulus_frame": first_frame,
        "summary": out.strip(),
    }


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--seconds", type=float, default=90.0)
    args = parser.parse_args()
    number = 97
    server = subprocess.Popen(["Xvfb", f":{number}", "-screen", "0", "1280x1024x24",
                               "-nolisten", "tcp"], stderr=subprocess.DEVNULL)
    time.sleep(1.0)
    try:
        with tempfile.TemporaryDirectory() as folder:
            for samples in (4, 0):
                for quad in (False, True):
                    result = present(f":{number}", args.seconds, quad, samples, folder)
                    print(json.dumps({k: round(v, 3) if isinstance(v, float) else v
                                      for k, v in result.items()}), flush=True)
    finally:
        server.terminate()


if __name__ == "__main__":
    main()
