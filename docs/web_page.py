"""docs/online.md's picture of the online edition: experiment 2's revision screen (the four
animations in 2x2, the second sheet open on the half away from its animation) in headless Chromium with software WebGL2,
reached as a participant reaches it, against `clapview web serve` on loopback (the
presentations shortened by the test-only &speed). Run: python docs/web_page.py OUT.png"""

import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from playwright.sync_api import sync_playwright


def main(out):
    with tempfile.TemporaryDirectory() as folder:
        site = Path(folder) / "site"
        subprocess.run([sys.executable, "-m", "clapview", "web", "build", "exp2", "--out",
                        str(site), "--lang", "en"], check=True, capture_output=True)
        with socket.socket() as probe:
            probe.bind(("127.0.0.1", 0))
            port = probe.getsockname()[1]
        server = subprocess.Popen([sys.executable, "-m", "clapview", "web", "serve", str(site),
                                   "--data", str(Path(folder) / "web.db"), "--port", str(port)],
                                  stderr=subprocess.PIPE, text=True)
        try:
            server.stderr.readline()  # serving ...
            time.sleep(1)
            with sync_playwright() as playwright:
                browser = playwright.chromium.launch(
                    executable_path=shutil.which("chromium"),
                    args=["--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                          "--no-sandbox"])
                page = browser.new_page(viewport={"width": 960, "height": 600})
                page.goto(f"http://127.0.0.1:{port}/index.html?participant=D1&speed=45")
                page.get_by_role("button", name="Start").click()
                page.locator("input.clapview-number").fill("24")
                page.keyboard.press("Enter")
                page.get_by_role("button", name="Female").click()
                for sheet in range(4):
                    page.wait_for_selector(".clapview-sheet", timeout=120_000)
                    for row in range(19):
                        page.keyboard.press("12345"[(row + sheet) % 5])
                    page.keyboard.press("Enter")
                    page.wait_for_selector(".clapview-sheet", state="detached",
                                           timeout=120_000)
                page.wait_for_selector(".clapview-finish", timeout=120_000)
                page.get_by_role("button", name="Sheet 2").click()
                page.wait_for_timeout(1500)
                page.screenshot(path=out)
                browser.close()
        finally:
            server.terminate()
            server.wait(timeout=30)


if __name__ == "__main__":
    main(sys.argv[1])
