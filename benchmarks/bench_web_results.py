"""The size of a whole session's JATOS result data (what one component result holds; JATOS
refuses more than jatos.resultData.maxSize, 5 MB by default, with HTTP 413) for exp1 and
exp2 at 60, 120, 240 and 500 Hz: as the page appends it (page.js's encodeIntervals, run
by Node.js in tests/js/result_size.mjs), without deflate (a browser without
CompressionStream), and with the intervals as the JSON list of milliseconds the page sent
before. Stamps: a vsync grid, Gaussian jitter, coarsened to the browser timer's resolution,
a share of refreshes missed (two kinds of browser below)."""

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parents[1] / "tests"))
from web_client import jatos_result_size  # noqa: E402

BROWSERS = {  # (timer resolution µs, jitter µs, share of refreshes missed)
    "steady": (5, 20, 0.005),    # Chrome, cross-origin isolated: 5 µs timestamps
    "coarse": (100, 200, 0.02),  # Chrome's 100 µs without isolation, a busy machine
}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rates", default="60,120,240,500")
    args = parser.parse_args()
    print("protocol  Hz  browser  before (MB)  now (MB)  without deflate (MB)")
    for protocol in ("exp1", "exp2"):
        for hz in (int(r) for r in args.rates.split(",")):
            for browser, (quantum, jitter, missed) in BROWSERS.items():
                size = jatos_result_size(protocol, hz, quantum, jitter, missed)
                if size is None:
                    sys.exit("Node.js is not installed")
                print(f"{protocol:8s} {hz:4d}  {browser:7s}  {size['before'] / 1e6:10.2f}  "
                      f"{size['bytes'] / 1e6:8.3f}  {size['bytes_without_deflate'] / 1e6:8.3f}",
                      flush=True)


if __name__ == "__main__":
    main()
