"""A 90 s live presentation under Xvfb, single view and 2x2 at 1280x1024 (issue 4).

Targets: 0 missed refreshes, flip-interval SD under 0.5 ms, resident memory flat (growth
under 5 MB), and under 1.5 s from the command to the first presented frame.
Run: python benchmarks/bench_player.py [--seconds 90] [--antialias analytic,none]
(starts its own Xvfb). First it paces 90 s of frames with nothing drawn: what the host
alone makes a process miss, the floor under every figure after it. Its first and last
lines time the same 8 ms of work on every CPU at once (bench_render.host_work_spread):
how fast the host ran around the presentations, which an idle floor does not show.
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

from bench_render import host_work_spread  # beside this script

from clapview.apps import pacing


def rss_mb(pid):
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return None


def host_floor(seconds, hz=75.0):
    """The same self-pacing with nothing drawn or presented: the refreshes this host
    itself makes a process miss (its vCPUs descheduled), the floor under the player's."""
    ifi = 1 / hz
    pacer = pacing.Pacer(ifi, time.perf_counter, time.sleep, self_paced=True)
    pacer.start(time.perf_counter())
    missed, flips, end = 0, [], time.perf_counter() + seconds
    while time.perf_counter() < end:
        refresh = pacer.next_refresh()
        pacer.wait_for(refresh)
        flip = time.perf_counter()
        missed += pacer.record_flip(flip)[1]
        flips.append(flip)
    _, sd, longest = pacing.interval_summary(flips)
    return {"mode": "host floor: pacing alone", "seconds": seconds, "frames": len(flips),
            "missed_refreshes": missed, "interval_ms_sd": sd, "interval_ms_max": longest}


def present(display, seconds, quad, antialias, folder):
    log = Path(folder) / f"frames-{'quad' if quad else 'single'}-{antialias}.csv"
    args = [sys.executable, "-m", "clapview", "play", "--size", "1280x1024",
            "--duration", str(seconds), "--frame-log", str(log), "--antialias", antialias]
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
    mean, sd, longest = pacing.interval_summary(flips)
    intervals = [(b - a) * 1000 for a, b in zip(flips, flips[1:])]  # for the on-time SD
    missed = [int(r["missed"]) for r in rows]
    draw_ms = [float(r["draw_ms"]) for r in rows]
    refresh_ms = 1000 / 75
    settled = [m for t, m in memory if t > 5]  # after start-up and the first allocations
    return {
        "mode": "2x2" if quad else "single", "antialias": antialias, "size": "1280x1024",
        "seconds": seconds,
        "frames": len(rows), "missed_refreshes": sum(missed),
        "late_frames": sum(1 for m in missed if m),
        # late although drawn within a refresh: the machine held them up, not the frame
        "late_frames_drawn_in_time": sum(1 for m, d in zip(missed, draw_ms)
                                         if m and d < refresh_ms),
        "draw_ms_median": statistics.median(draw_ms),
        "frames_drawn_over_a_refresh": sum(1 for d in draw_ms if d >= refresh_ms),
        "interval_ms_mean": mean,
        "interval_ms_sd": sd,
        "interval_ms_sd_on_time_frames": statistics.pstdev(
            [i for i, m in zip(intervals, missed[1:]) if m == 0] or [0.0]),
        "interval_ms_max": longest,
        "rss_mb_start": settled[0] if settled else None,
        "rss_mb_end": settled[-1] if settled else None,
        "rss_growth_mb": (settled[-1] - settled[0]) if settled else None,
        "seconds_to_first_stimulus_frame": first_frame,
        "summary": out.strip(),
        "exit_status": player.returncode,
        "stderr_last_line": (err.strip().splitlines() or [""])[-1],
    }


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--seconds", type=float, default=90.0)
    parser.add_argument("--antialias", default="analytic,none",
                        help="comma-separated modes to present with (default analytic,none)")
    args = parser.parse_args()
    number = 97
    server = subprocess.Popen(["Xvfb", f":{number}", "-screen", "0", "1280x1024x24",
                               "-nolisten", "tcp"], stderr=subprocess.DEVNULL)
    time.sleep(1.0)
    try:
        with tempfile.TemporaryDirectory() as folder:
            runs = [lambda: host_work_spread(300), lambda: host_floor(args.seconds)] + [
                lambda quad=quad, antialias=antialias: present(
                    f":{number}", args.seconds, quad, antialias, folder)
                for antialias in args.antialias.split(",") for quad in (False, True)] + [
                lambda: host_work_spread(300)]
            for run in runs:
                print(json.dumps({k: round(v, 3) if isinstance(v, float) else v
                                  for k, v in run().items()}), flush=True)
    finally:
        server.terminate()


if __name__ == "__main__":
    main()
