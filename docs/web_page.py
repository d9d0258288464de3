"""README's picture of the online edition's page: the live page of a built site (here
exp2's four conditions in 2x2) in headless Chromium with software WebGL2, served from
loopback, two seconds in. Run: python docs/web_page.py OUT.png"""

import functools
import shutil
import http.server
import sys
import tempfile
import threading
from pathlib import Path

from playwright.sync_api import sync_playwright

from clapview.web import build


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


def main(out):
    with tempfile.TemporaryDirectory() as folder:
        site = Path(folder) / "site"
        build.build_site("exp2", site, "en")
        handler = functools.partial(_Quiet, directory=str(site))
        server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
        threading.Thread(target=server.serve_forever, daemon=True).start()
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(
                executable_path=shutil.which("chromium"), args=["--use-angle=swiftshader",
                                                  "--enable-unsafe-swiftshader", "--no-sandbox"])
            page = browser.new_page(viewport={"width": 800, "height": 600})
            page.goto(f"http://127.0.0.1:{server.server_address[1]}/index.html"
                      "?live=1&quad=i,ii,iii,x&duration=2.5")
            page.wait_for_timeout(2200)
            page.screenshot(path=out)
            browser.close()
        server.shutdown()


if __name__ == "__main__":
    main(sys.argv[1])
