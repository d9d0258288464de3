"""What several test modules share."""

import subprocess
import sys


def run_clapview(*args, env=None, cwd=None, timeout=600):
    """`python -m clapview ARGS` as a user runs it: exit code, stdout and stderr."""
    return subprocess.run([sys.executable, "-m", "clapview", *args], capture_output=True,
                          text=True, env=env, cwd=cwd, timeout=timeout)


def screenshot(display):
    """The whole screen of an X display (Xvfb) as an RGB array, through python-xlib."""
    import numpy as np
    from Xlib import X
    from Xlib import display as xdisplay

    connection = xdisplay.Display(display)
    try:
        root = connection.screen().root
        geometry = root.get_geometry()
        image = root.get_image(0, 0, geometry.width, geometry.height, X.ZPixmap, 0xFFFFFFFF)
        pixels = np.frombuffer(image.data, np.uint8).reshape(geometry.height, geometry.width, 4)
        return pixels[..., 2::-1].copy()  # BGRX -> RGB
    finally:
        connection.close()
