"""The layout the design card names (shaders/ and stimuli/ at the checkout's top, beside the
package) survives `pip install .`: a wheel installed into a fresh virtual environment works
from a folder outside the checkout, with its own copy of the shaders and stimuli."""

import os
import site
import subprocess
import sys
from pathlib import Path

import pytest

CHECKOUT = Path(__file__).resolve().parent.parent
# the venv's own sys.path only: a PYTHONPATH naming a checkout would hide the installed copy
CLEAN_ENV = {name: value for name, value in os.environ.items() if name != "PYTHONPATH"}


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """A fresh venv (seeing this interpreter's packages for clapview's dependencies) with
    clapview installed from a wheel built from the checkout."""
    root = tmp_path_factory.mktemp("venv")
    venv = root / "venv"
    # no pip of its own (ensurepip took ~5 s): this interpreter's pip installs into it
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True,
                   timeout=300)
    python = venv / "bin" / "python"
    # this interpreter's site-packages after the venv's own, by a .pth: where this one is
    # itself a venv (README's commands make one), --system-site-packages would reach past it
    # to a base Python that has none of the dependencies
    own = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_path("
                          "'purelib'))"], capture_output=True, text=True, check=True,
                         timeout=60).stdout.strip()
    Path(own, "outer-site-packages.pth").write_text("\n".join(site.getsitepackages()) + "\n")
    wheels = root / "wheels"
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w",
                            str(wheels), str(CHECKOUT)],  # as `pip install .` builds it
                           capture_output=True, text=True, timeout=600)
    assert build.returncode == 0, build.stderr
    install = subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install",
                              "-q", "--no-deps", "--force-reinstall",
                              *map(str, wheels.glob("clapview-*.whl"))],
                             capture_output=True, text=True, timeout=600)
    assert install.returncode == 0, install.stderr
    elsewhere = root / "elsewhere"
    elsewhere.mkdir()
    return python, elsewhere


def test_an_installed_wheel_carries_the_shaders_and_stimuli(installed):
    python, elsewhere = installed
    where = subprocess.run(
        [str(python), "-c", "import clapview, clapview.shipped as s, "
         "clapview.stimulus.series_files as t; "
         "print(clapview.__file__); print(s.folder('shaders')); print(t.shipped_dir())"],
        capture_output=True, text=True, cwd=elsewhere, timeout=120, env=CLEAN_ENV)
    assert where.returncode == 0, where.stderr
    package, shaders, stimuli = map(Path, where.stdout.split())
    assert CHECKOUT not in package.parents  # the installed copy, not the checkout's
    assert shaders == package.parent / "data" / "shaders" and (shaders / "slab.vert").exists()
    assert stimuli == package.parent / "data" / "stimuli"
    assert (stimuli / "manifest.json").exists()


def test_the_installed_commands_work_from_another_folder(installed):
    python, elsewhere = installed
    check = subprocess.run([str(python), "-m", "clapview", "stimuli", "check"],
                           capture_output=True, text=True, cwd=elsewhere, timeout=300,
                           env=CLEAN_ENV)
    assert check.returncode == 0 and check.stdout.count(": ok") == 3, check.stderr
    out = elsewhere / "frame.png"
    snapshot = subprocess.run([str(python), "-m", "clapview", "snapshot", "--condition", "ii",
                               "--frame", "10", "--size", "160x128", "--out", str(out)],
                              capture_output=True, text=True, cwd=elsewhere, timeout=300,
                              env=CLEAN_ENV)
    assert snapshot.returncode == 0, snapshot.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the online edition's site, from the installed package's own scripts and shaders
    site = elsewhere / "site"
    built = subprocess.run([str(python), "-m", "clapview", "web", "build", "exp1", "--out",
                            str(site)], capture_output=True, text=True, cwd=elsewhere,
                           timeout=300, env=CLEAN_ENV)
    assert built.returncode == 0, built.stderr
    assert {p.name for p in site.iterdir()} >= {"index.html", "model.js", "render.js",
                                                "page.js", "clapview-data.js", "site.json"}
    assert {p.name for p in site.iterdir()} >= {"study.js", "experiment.js"}
    # the shipped stimulus sets, named from the installed package
    listed = subprocess.run([str(python), "-m", "clapview", "stimuli", "build-set", "paper",
                             "--out", str(elsewhere / "set"), "--dry-run"],
                            capture_output=True, text=True, cwd=elsewhere, timeout=300,
                            env=CLEAN_ENV)
    assert listed.returncode == 0, listed.stderr
    assert listed.stdout.splitlines()[-1].startswith("30 items, 60 tasks")
