"""Refresh the online edition's vendored libraries (clapview/web/vendor/) from npm: each
package pinned below, its browser build and stylesheet copied with its licence, and
versions.json naming what is there. The site carries these files, so a participant's
browser fetches nothing from elsewhere; run this (it needs npm and the registry) only to
change a version, then commit the result.

Run: python tools/vendor_web.py"""

import json
import shutil
import subprocess
import tarfile
import tempfile
from pathlib import Path

VENDOR = Path(__file__).parents[1] / "clapview" / "web" / "vendor"
# package -> (version, files taken from its tarball's package/ folder)
# (the experiment's screens are clapview's own plugins: clapview/web/static/experiment.js)
PACKAGES = {
    "jspsych": ("8.3.0", ("dist/index.browser.min.js", "css/jspsych.css")),
}
# jsPsych's packages are MIT-licensed (each package.json says so) but their tarballs carry
# no licence file: this is the licence text of the jsPsych repository (license.txt).
JSPSYCH_LICENSE = """The MIT License (MIT)

Copyright (c) 2014-2018 Joshua R. de Leeuw

Permission is hereby granted, free of charge, to any person obtaining a copy
of this software and associated documentation files (the "Software"), to deal
in the Software without restriction, including without limitation the rights
to use, copy, modify, merge, publish, distribute, sublicense, and/or sell
copies of the Software, and to permit persons to whom the Software is
furnished to do so, subject to the following conditions:

The above copyright notice and this permission notice shall be included in all
copies or substantial portions of the Software.

THE SOFTWARE IS PROVIDED "AS IS", WITHOUT WARRANTY OF ANY KIND, EXPRESS OR
IMPLIED, INCLUDING BUT NOT LIMITED TO THE WARRANTIES OF MERCHANTABILITY,
FITNESS FOR A PARTICULAR PURPOSE AND NONINFRINGEMENT. IN NO EVENT SHALL THE
AUTHORS OR COPYRIGHT HOLDERS BE LIABLE FOR ANY CLAIM, DAMAGES OR OTHER
LIABILITY, WHETHER IN AN ACTION OF CONTRACT, TORT OR OTHERWISE, ARISING FROM,
OUT OF OR IN CONNECTION WITH THE SOFTWARE OR THE USE OR OTHER DEALINGS IN THE
SOFTWARE.
"""


def folder_of(package):
    return package.replace("@jspsych/", "jspsych-")


def main():
    if VENDOR.exists():
        shutil.rmtree(VENDOR)
    VENDOR.mkdir(parents=True)
    versions = {}
    with tempfile.TemporaryDirectory() as work:
        for package, (version, files) in PACKAGES.items():
            name = subprocess.run(["npm", "pack", f"{package}@{version}", "--silent"], cwd=work,
                                  capture_output=True, text=True, check=True).stdout.split()[-1]
            target = VENDOR / folder_of(package)
            target.mkdir()
            with tarfile.open(Path(work) / name) as archive:
                meta = json.load(archive.extractfile("package/package.json"))
                for file in files:
                    (target / Path(file).name).write_bytes(
                        archive.extractfile(f"package/{file}").read())
            if meta.get("license") != "MIT":
                raise SystemExit(f"{package}: licence {meta.get('license')!r}, not MIT: check it")
            (target / "LICENSE").write_text(JSPSYCH_LICENSE)
            versions[package] = {"version": meta["version"], "license": meta["license"],
                                 "files": [Path(f).name for f in files]}
    (VENDOR / "versions.json").write_text(json.dumps(versions, indent=1) + "\n")
    print(json.dumps(versions, indent=1))


if __name__ == "__main__":
    main()
