"""`clapview web serve` under load (issue 18): N simulated participants complete experiment
2 at once through the API over loopback (as many threads, each its own connections), every
trial checked stored exactly once; POST latency median and p99.

Run: python benchmarks/bench_web.py [--participants 50]"""

import argparse
import sqlite3
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parents[1] / "tests"))
from web_client import Server, complete  # noqa: E402

from clapview.web import build  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--participants", type=int, default=50)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        site, database = Path(folder) / "site", Path(folder) / "web.db"
        build.build_site("exp2", site, "en")
        server = Server(site, database)
        latencies, failures = [], []

        def participant(k):
            try:
                complete(server, f"P{k}", seed=k, latencies=latencies)
            except Exception as error:  # noqa: BLE001 - counted and printed
                failures.append(repr(error))

        threads = [threading.Thread(target=participant, args=(k,))
                   for k in range(args.participants)]
        started = time.perf_counter()
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        wall = time.perf_counter() - started
        server.stop()
        with sqlite3.connect(database) as connection:
            sessions = connection.execute("SELECT COUNT(*) FROM sessions WHERE finished_at "
                                          "IS NOT NULL").fetchone()[0]
            sheets = connection.execute("SELECT COUNT(*) FROM sheets").fetchone()[0]
            singles = connection.execute("SELECT COUNT(*) FROM answers WHERE phase = "
                                         "'single'").fetchone()[0]
    ms = sorted(1000 * t for t in latencies)
    p99 = ms[min(len(ms) - 1, round(0.99 * (len(ms) - 1)))]
    print(f"{args.participants} participants at once, {len(ms)} POSTs in {wall:.1f} s "
          f"({time.strftime('%Y-%m-%d %H:%M')}): median {statistics.median(ms):.1f} ms, p99 "
          f"{p99:.1f} ms, max {ms[-1]:.1f} ms; finished sessions {sessions}, sheets {sheets} "
          f"(expected {args.participants * 5}), single answers {singles} (expected "
          f"{args.participants * 4 * 19}); failures {len(failures)}")
    for failure in failures[:5]:
        print("  ", failure)


if __name__ == "__main__":
    main()
