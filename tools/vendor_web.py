"""Refresh the vendored JavaScript from npm: the online edition's (clapview/web/vendor/),
which every built site carries, so a participant's browser fetches nothing from elsewhere;
and the tests' (tests/js/vendor/: the Khronos glTF validator, which checks the exported
.glb), so `pytest` needs no npm install. Each package pinned below, its files copied with
its licence, and versions.json in each folder naming what is there; run this (it needs npm
and the registry) only to change a version, then commit the result.

Run: python tools/vendor_web.py"""

import json
import shutil
import subprocess
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).parents[1]
VENDOR = ROOT / "clapview" / "web" / "vendor"
TESTS_VENDOR = ROOT / "tests" / "js" / "vendor"
# package -> (version, files taken from its tarball's package/ folder, the folder it goes
# to, its licence as its package.json names it)
# (the experiment's screens are clapview's own plugins: clapview/web/static/experiment.js)
PACKAGES = {
    "jspsych": ("8.3.0", ("dist/index.browser.min.js", "css/jspsych.css"), VENDOR, "MIT"),
    "gltf-validator": ("2.0.0-dev.3.10", ("index.js", "gltf_validator.dart.js",
                                          "package.json", "LICENSE", "NOTICES"),
                       TESTS_VENDOR, "Apache-2.0"),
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
    for folder in {destination for *_, destination, _ in PACKAGES.values()}:
        if folder.exists():
            shutil.rmtree(folder)
        folder.mkdir(parents=True)
    versions = {}
    with tempfile.TemporaryDirectory() as work:
        for package, (version, files, destination, licence) in PACKAGES.items():
            name = subprocess.run(["npm", "pack", f"{package}@{version}", "--silent"], cwd=work,
                                  capture_output=True, text=True, check=True).stdout.split()[-1]
            target = destination / folder_of(package)
            target.mkdir()
            with tarfile.open(Path(work) / name) as archive:
                meta = json.load(archive.extractfile("package/package.json"))
                for file in files:
                    (target / Path(file).name).write_bytes(
                        archive.extractfile(f"package/{file}").read())
            if meta.get("license") != licence:
                raise SystemExit(f"{package}: licence {meta.get('license')!r}, not "
                                 f"{licence}: check it")
            if not (target / "LICENSE").exists():  # jsPsych's tarballs carry none
                (target / "LICENSE").write_text(JSPSYCH_LICENSE)
            versions.setdefault(destination, {})[package] = {
                "version": meta["version"], "license": meta["license"],
                "files": sorted({Path(f).name for f in files} | {"LICENSE"})}
    for destination, listed in versions.items():
        (destination / "versions.json").write_text(json.dumps(listed, indent=1) + "\n")
        print(json.dumps(listed, indent=1))


if __name__ == "__main__":
    main()
