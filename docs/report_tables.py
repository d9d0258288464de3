"""docs/analysis.md's picture of a report's table 4 (a) and table 6 (a): cut from report.html with its
own style, rendered by headless Chromium. Run: python docs/report_tables.py REPORT_DIR OUT.png"""

import re
import subprocess
import sys
import tempfile
from pathlib import Path


def main(report, out):
    page = (Path(report) / "report.html").read_text(encoding="utf-8")
    head = page[:page.index("<body>")]
    parts = []
    for name in ("table4a", "table6a"):
        start = page.index(f'<p class="caption" id="{name}">')
        end = page.index("</table>", start) + len("</table>")
        note = re.match(r'\s*(<p class="note">.*?</p>)', page[end:], re.S)
        parts.append(page[start:end] + (note.group(1) if note else ""))
    with tempfile.TemporaryDirectory() as folder:
        cut = Path(folder) / "tables.html"
        cut.write_text(head + "<body style='margin:12px'>" + "\n".join(parts)
                       + "</body></html>", encoding="utf-8")
        subprocess.run(["chromium", "--headless", "--no-sandbox", "--disable-gpu",
                        "--no-first-run", "--disable-background-networking",
                        "--disable-component-update", "--disable-sync", "--hide-scrollbars",
                        f"--user-data-dir={folder}/profile", "--window-size=760,390",
                        f"--screenshot={Path(out).resolve()}", cut.as_uri()],
                       check=True, capture_output=True, timeout=120)


if __name__ == "__main__":
    main(*sys.argv[1:3])
