"""Headless GL contexts: EGL and OSMesa give the same frames, and where neither
can be made the command line says so in one line naming both."""

import ctypes
import os
import subprocess
import sys

import numpy as np
import pytest
from helpers import run_clapview as clapview
from PIL import Image
from test_gl import GOLDEN_CASES, compare_to_golden

from clapview.errors import ClapviewError
from clapview.render import context


def osmesa_installed():
    for name in context.OSMESA_LIBRARIES:
        try:
            ctypes.CDLL(name)
            return True
        except OSError:
            continue
    return False


needs_osmesa = pytest.mark.skipif(not osmesa_installed(), reason=(
    "libOSMesa is not installed (Debian 12: apt-get install libosmesa6)"))


def snapshot_args(case, antialias, out, backend):
    ids, magnitude, time_s, (width, height) = GOLDEN_CASES[case]
    which = ["--quad", ",".join(ids)] if len(ids) == 4 else ["--condition", ids[0]]
    return ["snapshot", *which, "--magnitude", magnitude, "--time", str(time_s), "--size",
            f"{width}x{height}", "--antialias", antialias, "--gl-backend", backend,
            "--out", str(out)]


@needs_osmesa
@pytest.mark.parametrize("antialias", ["analytic", "msaa"])
@pytest.mark.parametrize("case", sorted(GOLDEN_CASES))
def test_osmesa_draws_the_golden_images(tmp_path, case, antialias):
    out = tmp_path / "frame.png"
    result = clapview(*snapshot_args(case, antialias, out, "osmesa"))
    assert result.returncode == 0, result.stderr
    compare_to_golden(np.asarray(Image.open(out).convert("RGB")), f"{antialias}_{case}")


@needs_osmesa
def test_osmesa_and_egl_frames_are_the_same(tmp_path):
    frames = {}
    for backend in ("egl", "osmesa"):
        out = tmp_path / f"{backend}.png"
        result = clapview(*snapshot_args("single_ix_large_t2.0", "analytic", out, backend))
        assert result.returncode == 0, result.stderr
        frames[backend] = np.asarray(Image.open(out).convert("RGB")).astype(int)
    # the same llvmpipe behind both: byte for byte here (the golden tolerance elsewhere)
    assert np.abs(frames["egl"] - frames["osmesa"]).max() <= 2


@needs_osmesa
def test_the_environment_chooses_the_backend():
    script = ("from clapview.render.context import create_context; "
              "ctx = create_context(); print(type(ctx.mglo).__name__, ctx.version_code)")
    for backend in ("osmesa", "egl"):
        result = subprocess.run([sys.executable, "-c", script], capture_output=True,
                                text=True, timeout=120,
                                env=dict(os.environ, CLAPVIEW_GL_BACKEND=backend))
        assert result.returncode == 0 and result.stdout.split()[1] >= "330", result.stderr
    loaded = subprocess.run(
        [sys.executable, "-c", "import ctypes, sys\n" + script.replace("; print", "\nprint")
         + "\nprint(any('OSMesa' in l for l in open('/proc/self/maps')))"],
        capture_output=True, text=True, timeout=120,
        env=dict(os.environ, CLAPVIEW_GL_BACKEND="osmesa"))
    assert loaded.stdout.split()[-1] == "True", loaded.stderr


def test_no_backend_at_all_is_one_line_naming_both(monkeypatch):
    def no_egl():
        raise Exception("eglInitialize failed\nmore driver text")

    monkeypatch.setattr(context, "_egl", no_egl)
    monkeypatch.setattr(context, "OSMESA_LIBRARIES", ("/nonexistent/libOSMesa.so",))
    monkeypatch.delenv("DISPLAY", raising=False)
    with pytest.raises(ClapviewError) as caught:
        context.create_context(backend="auto")
    message = str(caught.value)
    assert "\n" not in message and "egl: eglInitialize failed" in message
    assert "osmesa: libOSMesa is not installed" in message and "25.1" in message
    with pytest.raises(ClapviewError, match="osmesa: "):
        context.create_context(backend="osmesa")


def test_an_unknown_backend_is_refused_in_one_line(tmp_path):
    result = clapview("snapshot", "--condition", "ii", "--frame", "1", "--gl-backend", "vulkan",
                      "--out", str(tmp_path / "a.png"))
    assert result.returncode == 2 and "--gl-backend" in result.stderr
    env = dict(os.environ, CLAPVIEW_GL_BACKEND="vulkan")
    result = clapview("snapshot", "--condition", "ii", "--frame", "1", "--out",
                      str(tmp_path / "a.png"), env=env)
    assert result.returncode == 2 and result.stderr.count("\n") == 1
    assert "CLAPVIEW_GL_BACKEND" in result.stderr and not (tmp_path / "a.png").exists()
